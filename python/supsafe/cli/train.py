"""`supsafe train` and `supsafe evaluate`.

Numbers are checked by supsafe itself (options.int_option), so every bad value is one line on
stderr naming the option, with a non-zero exit, like every other supsafe error."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import SupsafeError
from ..rl.train_config import DEFAULT_SELECT_ROUNDS, SUPERVISED_UPDATE_EVERY, TrainConfig, select_every
from ..track.maps import DEFAULT_MAP
from . import format as fmt
from .options import (
    MAP_HELP,
    TRAINED_MODES_DEFAULT,
    add_despeckle,
    add_extract_centerline,
    add_force,
    add_json,
    add_kernel_options,
    add_map,
    add_modes,
    add_out,
    add_seed,
    add_speed_options,
    add_steps,
    despeckle_option,
    extract_centerline_if_asked,
    kernel_max_speed,
    load_kernel_option,
    modes_option,
    refuse_modes_with_kernel_file,
    speed_options,
)
from .options import int_option as _int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a TD3 agent with the supervisor or the conventional baseline",
        description="Train TD3 on the simulator. With --json the last line is one JSON object "
        "(steps, training_crashes, interventions, wall_s, ...).",
    )
    add_map(p, default_text=f"{DEFAULT_MAP}, the lab map")
    add_extract_centerline(p)
    add_despeckle(p)
    p.add_argument("--method", default=None, help="supervisor or baseline (default: supervisor)")
    add_steps(p, "environment steps to train for", default_text=str(TrainConfig.steps))
    add_seed(p)
    add_out(p, "run directory")
    p.add_argument("--schedule", default="every_step",
                   help="every_step, or paper: 20 steps, then 20 updates (default: %(default)s)")
    add_kernel_options(p, profile_default=None, profile_default_text="robust; with --kernel: the file's")
    add_speed_options(p, default_text="the paper's constant 2 m/s; with a --kernel of speed modes: its top speed")
    add_modes(p, default_text=TRAINED_MODES_DEFAULT)
    p.add_argument("--log-format", default="csv",
                   help="csv, jsonl, or mcap: the run directory becomes a ROS 2 bag (log.mcap, metadata.yaml; "
                   "needs the mcap extra; docs/logs.md) (default: %(default)s)")
    p.add_argument("--checkpoint-every", default="1000", metavar="N",
                   help="steps between checkpoints (default: %(default)s)")
    p.add_argument("--select-rounds", default=str(DEFAULT_SELECT_ROUNDS), metavar="N",
                   help="agent selection: validation rounds over the run, one every steps/rounds steps; 0: the "
                   "result is the agent trained last, as in the paper (default: %(default)s)")
    p.add_argument("--update-every", default=None, metavar="N",
                   help=f"one TD3 update every N steps, every_step schedule (default: {SUPERVISED_UPDATE_EVERY} "
                   "for the supervisor, 1 for the baseline, as in the study)")
    p.add_argument("--noise-final", default="paper", metavar="STD",
                   help="exploration noise std at the last step, linear from 0.1; paper: a constant 0.1 "
                   "(default: %(default)s)")
    p.add_argument("--select-laps", default="20", metavar="N",
                   help="validation laps (a quarter of the track each) per candidate and round (default: %(default)s)")
    p.add_argument("--resume", action="store_true", help="continue the run in DIR from its last checkpoint")
    add_force(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_json(p)
    p.set_defaults(func=_train)

    e = sub.add_parser(
        "evaluate",
        help="run test laps with a trained agent (supervisor removed)",
        description="Test laps from start poses spread along the centerline, deterministic policy. "
        "With --json the last line is one JSON object (success_rate, lap_time_s, distance_m, "
        "mean_abs_steering, total_curvature, crashes, ...).",
    )
    e.add_argument("run_dir", metavar="DIR", help="a training run directory (or an agent .pt file)")
    add_map(e, default_text="the training map", help=MAP_HELP + " to test on")
    add_extract_centerline(e)
    add_despeckle(e)
    e.add_argument("--laps", default=None, metavar="N", help="test laps (default: the run's eval_laps, 20)")
    e.add_argument("--with-supervisor", action="store_true", help="keep the supervisor on during the test laps")
    e.add_argument("--last", action="store_true",
                   help="test the agent trained last (agent_last.pt) instead of the selected one (agent.pt)")
    add_kernel_options(e, profile_default=None, profile_default_text="the run's; with --kernel: the file's")
    add_speed_options(e, default_text="the run's; for an agent file alone: constant speed")
    add_modes(e, default_text="the run's; needs --with-supervisor")
    e.add_argument("--log-format", default=None, choices=("mcap",),
                   help="mcap: also record the laps as a ROS 2 bag, DIR/eval<suffix>_bag/ (default: none)")
    add_json(e)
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
    from ..rl.training import load_run_config, make_training_env, make_validator, train
    from ..track.maps import load_map, resolve_map

    if args.resume and args.force:
        raise SupsafeError("choose either --resume or --force, not both")
    refuse_modes_with_kernel_file(args.kernel, modes_option(args))
    if args.resume:
        saved = load_run_config(args.out)
        config = saved
        if args.steps is not None:
            config.steps = _int("steps", args.steps)
        despeckle = despeckle_option(args)
        max_speed, speeds, mu = speed_options(args)
        for flag, name in ((args.map, "map"), (args.method, "method"), (despeckle, "despeckle"),
                           (max_speed, "max_speed"), (speeds, "speeds"), (mu, "mu"),
                           (modes_option(args), "kernel_modes")):
            if flag is not None and flag != getattr(saved, name):
                raise SupsafeError(
                    f"{args.out}: the run was started with {name}={getattr(saved, name)!r}, not {flag!r}")
    else:
        map_name = args.map or DEFAULT_MAP
        resolve_map(map_name)  # unknown map: lists the shipped ones
        steps = _int("steps", args.steps) if args.steps is not None else TrainConfig.steps
        method = args.method or "supervisor"
        max_speed, speeds, mu = speed_options(args)
        if args.update_every is not None:
            update_every = _int("update-every", args.update_every)
        else:
            update_every = SUPERVISED_UPDATE_EVERY if method == "supervisor" and args.schedule == "every_step" else 1
        config = TrainConfig(
            map=map_name,
            despeckle=despeckle_option(args),
            method=method,
            update_every=update_every,
            steps=steps,
            select_every=select_every(steps, _int("select-rounds", args.select_rounds, minimum=0)),
            select_laps=_int("select-laps", args.select_laps),
            exploration_noise_final=noise_final_option(args.noise_final),
            seed=_int("seed", args.seed, minimum=0),
            out_dir=args.out,
            schedule=args.schedule,
            kernel_profile=args.kernel_profile or "robust",
            log_format=args.log_format,
            checkpoint_every=_int("checkpoint-every", args.checkpoint_every),
            max_speed=max_speed,
            speeds=speeds,
            mu=mu,
            kernel_modes=modes_option(args),
        )
    config.out_dir = args.out
    config.progress = not args.no_progress and sys.stderr.isatty()
    extract_centerline_if_asked(args, config.map, despeckle=config.despeckle)
    # The map and its centerline checked before anything is written or built.
    track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
    if args.kernel is not None:
        # The given kernel replaces the cached one, in training and in validation; its file says its profile.
        kernel = load_kernel_option(args.kernel, track_map, args.kernel_profile)
        config.kernel_profile = kernel.params.to_dict()["profile"]
        config.max_speed = kernel_max_speed(args.kernel, kernel, config.max_speed)
    config.validate()
    if args.kernel is None:
        config.supervisor_kernel_params()  # a kernel value out of range (--modes 100): one line, before any work
    env = validator = None
    if args.kernel is not None:
        env, _ = make_training_env(config, track_map, kernel=kernel)
        validator = make_validator(config, track_map, kernel) if config.select_every > 0 else None
    summary = train(config, resume=args.resume, force=args.force, env=env, validator=validator)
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
            f"trained {fmt.count(summary['steps'], 'step')} ({config.method}, map {config.map}, seed {config.seed}) "
            f"in {fmt.seconds(summary['wall_s'])}: {fmt.count(summary['training_crashes'], 'crash')}, "
            f"{fmt.count(summary['interventions'], 'intervention')}, {fmt.count(summary['laps'], 'lap')}; "
            f"agent in {args.out}/agent.pt{chosen}"
        )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from ..rl.evaluation import evaluate_run
    from ..rl.training import load_run_config

    laps = _int("laps", args.laps) if args.laps is not None else None
    if args.kernel is not None and not args.with_supervisor:
        raise SupsafeError("--kernel is for the supervisor: give --with-supervisor too")
    modes = modes_option(args)
    if modes is not None and not args.with_supervisor:
        raise SupsafeError("--modes is the supervisor's kernel: give --with-supervisor too")
    refuse_modes_with_kernel_file(args.kernel, modes)
    if args.extract_centerline:
        map_name = args.map or (load_run_config(args.run_dir).map if Path(args.run_dir).is_dir() else None)
        if map_name is None:
            raise SupsafeError(f"{args.run_dir}: an agent file alone does not say its map: give --map")
        extract_centerline_if_asked(args, map_name)
    max_speed, speeds, mu = speed_options(args)
    result = evaluate_run(
        args.run_dir, map_name=args.map, laps=laps, with_supervisor=args.with_supervisor,
        kernel_profile=args.kernel_profile, kernel=args.kernel, last=args.last, despeckle=despeckle_option(args),
        log_format=args.log_format, max_speed=max_speed, speeds=speeds, mu=mu, modes=modes,
    )
    metrics = result["metrics"]
    if args.json:
        print(json.dumps(metrics))
    else:
        nlt = metrics.get("normalised_lap_time")
        print(
            f"{fmt.count(metrics['laps'], 'test lap')} on {metrics['map']}"
            f"{' (supervisor on)' if metrics['with_supervisor'] else ''}: "
            f"success {fmt.percent(metrics['success_rate'], 0)}, "
            f"lap time {fmt.seconds(metrics['lap_time_s'])}"
            f"{'' if nlt is None else f' (normalised {nlt:.3f})'}, distance {_num(metrics['distance_m'], '.1f')} m, "
            f"mean |steering| {metrics['mean_abs_steering']:.3f} rad, total curvature "
            f"{_num(metrics['total_curvature'], '.1f')} 1/m, speed mean {_num(metrics['mean_speed_m_s'], '.2f')} / "
            f"max {_num(metrics['max_speed_m_s'], '.2f')} m/s, {fmt.count(metrics['crashes'], 'crash')}"
        )
        if result.get("path"):
            print(f"written to {result['path']}")
    return 0


def _num(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)
