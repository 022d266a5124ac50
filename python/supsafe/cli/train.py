"""`supsafe train` and `supsafe evaluate`.

Arguments are checked by supsafe itself (not by argparse `choices`/`type`), so every bad value is
one line on stderr with a non-zero exit, like every other supsafe error."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import SupsafeError
from ..rl.training import DEFAULT_SELECT_ROUNDS, SUPERVISED_UPDATE_EVERY, select_every
from .options import int_option as _int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a TD3 agent with the supervisor or the conventional baseline",
        description="Train TD3 on the simulator. With --json the last line is one JSON object "
        "(steps, training_crashes, interventions, wall_s, ...).",
    )
    p.add_argument("--map", default=None, help="shipped map name or map yaml (default: the lab map)")
    p.add_argument("--method", default=None, help="supervisor (default) or baseline")
    p.add_argument("--steps", default=None, help="environment steps (default 6000)")
    p.add_argument("--seed", default="0", help="random seed (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory (must not exist)")
    p.add_argument("--schedule", default="every_step", help="every_step (default) or car (20 steps, then 20 updates)")
    p.add_argument("--kernel-profile", default="robust", help="robust (default) or paper")
    p.add_argument("--log-format", default="csv", help="csv (default) or jsonl")
    p.add_argument("--checkpoint-every", default="1000", help="steps between checkpoints (default 1000)")
    p.add_argument("--select-rounds", default=str(DEFAULT_SELECT_ROUNDS),
                   help=f"agent selection: validation rounds over the run (default {DEFAULT_SELECT_ROUNDS}, one every "
                   "steps/rounds steps; 0: the result is the agent trained last, as in the paper)")
    p.add_argument("--update-every", default=None,
                   help=f"one TD3 update every N steps (every_step schedule; default {SUPERVISED_UPDATE_EVERY} for the "
                   "supervisor, 1 for the baseline, as in the study)")
    p.add_argument("--noise-final", default="paper",
                   help="exploration noise std at the last step, linear from 0.1 ('paper', the default: constant 0.1)")
    p.add_argument("--select-laps", default="20",
                   help="validation laps (a quarter of the track each) per candidate and round (default 20)")
    p.add_argument("--resume", action="store_true", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--force", action="store_true", help="replace a previous run in DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="end with one JSON object of the summary")
    p.set_defaults(func=_train)

    e = sub.add_parser(
        "evaluate",
        help="run test laps with a trained agent (supervisor removed)",
        description="Test laps from start poses spread along the centerline, deterministic policy. "
        "With --json the last line is one JSON object (success_rate, lap_time_s, distance_m, "
        "mean_abs_steering, total_curvature, crashes, ...).",
    )
    e.add_argument("run_dir", metavar="DIR", help="a training run directory (or an agent .pt file)")
    e.add_argument("--map", default=None, help="map to test on (default: the training map)")
    e.add_argument("--laps", default=None, help="test laps (default: the run's eval_laps, 20)")
    e.add_argument("--with-supervisor", action="store_true", help="keep the supervisor on during the test laps")
    e.add_argument("--last", action="store_true",
                   help="test the agent trained last (agent_last.pt) instead of the selected one (agent.pt)")
    e.add_argument("--kernel-profile", default=None, help="kernel profile with --with-supervisor (default: the run's)")
    e.add_argument("--json", action="store_true", help="end with one JSON object of the metrics")
    e.set_defaults(func=_evaluate)


def noise_final_option(text: str) -> float | None:
    """``--noise-final``: a non-negative number, or 'paper' for the paper's constant noise."""
    if text == "paper":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value >= 0.0 and value < float("inf")):
        raise SupsafeError(f"--noise-final must be a non-negative number or 'paper', got {text!r}")
    return value


def _train(args: argparse.Namespace) -> int:
    from ..track.maps import DEFAULT_MAP, resolve_map
    from ..rl.training import TrainConfig, load_run_config, train

    if args.resume and args.force:
        raise SupsafeError("choose either --resume or --force, not both")
    if args.resume:
        saved = load_run_config(args.out)
        config = saved
        if args.steps is not None:
            config.steps = _int("steps", args.steps)
        for flag, name in ((args.map, "map"), (args.method, "method")):
            if flag is not None and flag != getattr(saved, name):
                raise SupsafeError(f"{args.out}: the run was started with {name}={getattr(saved, name)!r}, not {flag!r}")
    else:
        map_name = args.map or DEFAULT_MAP
        resolve_map(map_name)  # unknown map: lists the shipped ones
        steps = _int("steps", args.steps) if args.steps is not None else 6000
        method = args.method or "supervisor"
        if args.update_every is not None:
            update_every = _int("update-every", args.update_every)
        else:
            update_every = SUPERVISED_UPDATE_EVERY if method == "supervisor" and args.schedule == "every_step" else 1
        config = TrainConfig(
            map=map_name,
            method=method,
            update_every=update_every,
            steps=steps,
            select_every=select_every(steps, _int("select-rounds", args.select_rounds, minimum=0)),
            select_laps=_int("select-laps", args.select_laps),
            exploration_noise_final=noise_final_option(args.noise_final),
            seed=_int("seed", args.seed, minimum=0),
            out_dir=args.out,
            schedule=args.schedule,
            kernel_profile=args.kernel_profile,
            log_format=args.log_format,
            checkpoint_every=_int("checkpoint-every", args.checkpoint_every),
        )
    config.out_dir = args.out
    config.progress = not args.no_progress and sys.stderr.isatty()
    config.validate()
    summary = train(config, resume=args.resume, force=args.force)
    summary.pop("agent", None)
    summary.pop("last_agent", None)
    if args.json:
        print(json.dumps(summary))
    else:
        sel = summary.get("selection")
        chosen = "" if not sel or sel["step"] is None else (
            f" (selected: the {sel['actor']} actor at step {sel['step']}, {sel['score']['clean_laps']}/"
            f"{sel['score']['laps']} validation laps completed alone; the last agent is in agent_last.pt)")
        print(
            f"trained {summary['steps']} steps ({config.method}, map {config.map}, seed {config.seed}) in "
            f"{summary['wall_s']:.1f} s: {summary['training_crashes']} crashes, {summary['interventions']} "
            f"interventions, {summary['laps']} laps; agent in {args.out}/agent.pt{chosen}"
        )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from ..rl.evaluation import evaluate_run

    laps = _int("laps", args.laps) if args.laps is not None else None
    result = evaluate_run(
        args.run_dir, map_name=args.map, laps=laps, with_supervisor=args.with_supervisor,
        kernel_profile=args.kernel_profile, last=args.last,
    )
    metrics = result["metrics"]
    if args.json:
        print(json.dumps(metrics))
    else:
        nlt = metrics.get("normalised_lap_time")
        print(
            f"{metrics['laps']} test laps on {metrics['map']}"
            f"{' (supervisor on)' if metrics['with_supervisor'] else ''}: success {metrics['success_rate']:.0%}, "
            f"lap time {_num(metrics['lap_time_s'], '.2f')} s"
            f"{'' if nlt is None else f' (normalised {nlt:.3f})'}, distance {_num(metrics['distance_m'], '.1f')} m, "
            f"mean |steering| {metrics['mean_abs_steering']:.3f} rad, total curvature "
            f"{_num(metrics['total_curvature'], '.1f')} 1/m, crashes {metrics['crashes']}"
        )
        if result.get("path"):
            print(f"written to {result['path']}")
    return 0


def _num(v, fmt: str) -> str:
    return "n/a" if v is None else format(v, fmt)
