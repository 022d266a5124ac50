"""`supsafe reproduce sim|real|speed`: the paper's simulation study, the real-car study (on the
reality-profile simulator) and the speed study (issue 12). The defaults the help states are read from the
study configs."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..studies.real import RealStudyConfig, run_real_study
from ..studies.sim import PAPER_MAPS, StudyConfig, run_study
from ..studies.speed import SPEED_METHODS, SpeedStudyConfig, run_speed_study
from .backend_options import add_backend_options, backend_from_args
from .options import (
    add_force,
    add_json,
    add_kernel_options,
    add_out,
    add_seed,
    int_option,
    non_negative_float_option,
    positive_float_option,
)
from .options import optional_int_option as _int
from .train import noise_final_option


def _default(config_cls, field: str) -> str:
    """A study parameter's default as the help states it: ``20``, or ``20; --quick 5``."""
    full, quick = (getattr(c, field) for c in (config_cls(), config_cls.quick_version()))
    text = lambda v: f"{v:g}" if isinstance(v, float) else " ".join(v) if isinstance(v, tuple) else str(v)  # noqa: E731
    return text(full) if full == quick else f"{text(full)}; --quick {text(quick)}"


def _add_study_grid(p: argparse.ArgumentParser, config, *, maps_default: str, quick_help: str) -> None:
    """The options sim and speed share: the output, the maps x seeds grid, --quick, the workers, the
    training steps and test laps (defaults from the study's ``config`` class)."""
    add_out(p, "output directory")
    p.add_argument("--maps", nargs="+", default=None, metavar="MAP", help=f"maps (default: {maps_default})")
    p.add_argument("--seeds", default=None, metavar="N",
                   help=f"seeds per map and method (default: {_default(config, 'seeds')})")
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument("--jobs", default=None, metavar="N",
                   help="worker processes, or the CPUs of a local Ray cluster (default: the CPU count)")
    p.add_argument("--baseline-steps", default=None, metavar="N",
                   help=f"the baseline's training steps (default: {_default(config, 'baseline_steps')})")
    p.add_argument("--supervisor-steps", default=None, metavar="N",
                   help=f"the supervised training steps (default: {_default(config, 'supervisor_steps')})")
    p.add_argument("--laps", default=None, metavar="N",
                   help=f"test laps per agent (default: {_default(config, 'eval_laps')})")


def _add_sim(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim",
        help="the simulation study: 4 maps x seeds x {baseline, supervisor}, figures and a report",
        description="Trains every agent in parallel worker processes, tests each with the supervisor removed, "
        "and writes DIR/report.md with figures. Reads the paper's maps from <repo>/../shared/maps. Each run is a row "
        "of DIR/results.json as soon as it ends: a second call on the same DIR skips the finished runs.",
    )
    _add_study_grid(p, StudyConfig, maps_default=" ".join(PAPER_MAPS),
                    quick_help="a few-minute version of the same pipeline")
    add_kernel_options(p, kernel_file=False)
    p.add_argument("--select-rounds", default=None, metavar="N",
                   help="agent-selection rounds per run, both methods; 0: test the agent trained last "
                   f"(default: {_default(StudyConfig, 'select_rounds')})")
    p.add_argument("--select-laps", default=None, metavar="N",
                   help=f"validation laps per candidate and round (default: {_default(StudyConfig, 'select_laps')})")
    p.add_argument("--noise-final", default=None, metavar="STD",
                   help="exploration noise std at the end of each run, linear from 0.1; paper: a constant 0.1 "
                   "(default: paper)")
    p.add_argument("--shared", default=None, metavar="DIR", help="directory holding maps/ (default: <repo>/../shared)")
    p.add_argument("--log-format", choices=("csv", "jsonl", "mcap"), default="csv",
                   help="each run's per-step log; mcap: every run directory is a ROS 2 bag (needs the mcap extra; "
                   "docs/logs.md) (default: %(default)s)")
    add_backend_options(p)
    add_force(p)
    add_json(p)
    p.set_defaults(func=_sim)


def _add_real(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "real",
        help="the real-car study on the reality-profile simulator: transferred baseline vs online supervised training",
        description="Trains the baseline in the nominal simulator, trains supervised agents online in real time on "
        "the reality profile (paper and continuous schedules), tests all of them in simulation and reality on both "
        "environments, and writes DIR/report.md with the paper's table and figures.",
    )
    add_out(p, "output directory")
    p.add_argument("--quick", action="store_true", help="a few-minute version of the same pipeline")
    p.add_argument("--baseline-steps", type=int, default=None, metavar="N",
                   help=f"baseline training steps (default: {_default(RealStudyConfig, 'baseline_steps')})")
    p.add_argument("--train-laps", type=float, default=None, metavar="N",
                   help=f"online training laps (default: {_default(RealStudyConfig, 'train_laps')})")
    p.add_argument("--test-laps", type=int, default=None, metavar="N",
                   help=f"test laps per agent, env and world (default: {_default(RealStudyConfig, 'test_laps')})")
    p.add_argument("--schedules", nargs="+", choices=("paper", "continuous"), default=None, metavar="NAME",
                   help="online schedules to train, paper or continuous "
                   f"(default: {_default(RealStudyConfig, 'schedules')})")
    p.add_argument("--updates-per-tick", type=int, default=None, metavar="N",
                   help="continuous schedule: updates per tick; the paper schedule spends 1 per step "
                   f"(default: {_default(RealStudyConfig, 'updates_per_tick')})")
    p.add_argument("--range-scale", type=float, default=None, metavar="M",
                   help=f"observation range scale [m] (default: {_default(RealStudyConfig, 'range_scale')})")
    p.add_argument("--mode", choices=("thread", "interleaved", "process"), default=RealStudyConfig.mode,
                   help="how training runs between ticks on the wall clock (default: %(default)s)")
    add_kernel_options(p, kernel_file=False)
    add_seed(p)
    p.add_argument("--simulated-clock", action="store_true",
                   help="run the online phase on a simulated clock (fast, deterministic) instead of in real time")
    p.add_argument("--log-format", choices=("csv", "mcap"), default="csv",
                   help="mcap: the baseline's run is a ROS 2 bag and each online run also records online.mcap "
                   "(needs the mcap extra; docs/logs.md) (default: %(default)s)")
    p.add_argument("--jobs", default=None, metavar="N",
                   help="agents trained at once (local worker processes, or a local Ray cluster's CPUs); more than "
                   "1 makes the real-time online runs share the CPUs (default: 1, one after the other in this process)")
    add_backend_options(p)
    add_force(p)
    add_json(p)
    p.set_defaults(func=_real)


def _add_speed(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "speed",
        help="the speed study: maps x seeds x {supervised at 2 m/s, supervised choosing speed, baseline choosing "
        "speed}, figures and a report",
        description="Trains supervised agents at the constant 2 m/s, supervised agents choosing their speed up to "
        "the speed kernel's top (reward: -1 at an intervention, else 2 per metre of progress less 0.005 a step) and "
        "baseline agents "
        "choosing their speed, tests each with the supervisor removed (lap time, success, mean and top speed), and "
        "writes DIR/report.md with figures. Kernels are built once per map before any run; each run is a row of "
        "DIR/results.json as soon as it ends: a second call on the same DIR skips the finished runs.",
    )
    _add_study_grid(p, SpeedStudyConfig, maps_default=_default(SpeedStudyConfig, "maps"),
                    quick_help="the same pipeline on the lab maps, short training")
    p.add_argument("--max-speed", default=None, metavar="V",
                   help=f"the speed kernel's and the agents' top speed [m/s] "
                   f"(default: {_default(SpeedStudyConfig, 'max_speed')})")
    p.add_argument("--speeds", default=None, metavar="N", help="speed levels of the speed kernel (default: one per "
                   "0.5 m/s)")
    p.add_argument("--cells-per-metre", default=None, metavar="C",
                   help=f"the speed kernel's grid (default: {_default(SpeedStudyConfig, 'kernel_cells_per_metre')})")
    p.add_argument("--modes", default=None, metavar="N",
                   help=f"steering levels per speed of the speed kernel "
                   f"(default: {_default(SpeedStudyConfig, 'kernel_modes')})")
    p.add_argument("--mu", default=None, metavar="MU", help="floor friction the speed kernel assumes "
                   "(default: the vehicle model's)")
    p.add_argument("--select-rounds", default=None, metavar="N",
                   help="agent-selection rounds per run; 0: test the agent trained last "
                   f"(default: {_default(SpeedStudyConfig, 'select_rounds')})")
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD", choices=SPEED_METHODS,
                   help=f"the methods to run, some of {', '.join(SPEED_METHODS)} (default: all three)")
    p.add_argument("--progress-reward", default=None, metavar="W",
                   help="the speed-choosing supervised agents' reward per metre of progress (0: the paper's reward) "
                   f"(default: {_default(SpeedStudyConfig, 'progress_reward')})")
    p.add_argument("--step-cost", default=None, metavar="C",
                   help="their cost per step without an intervention (0: none) "
                   f"(default: {_default(SpeedStudyConfig, 'step_cost')})")
    p.add_argument("--shared", default=None, metavar="DIR", help="directory holding maps/ (default: <repo>/../shared)")
    add_backend_options(p)
    add_force(p)
    add_json(p)
    p.set_defaults(func=_speed)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("reproduce", help="reproduce the paper's experiments")
    targets = parser.add_subparsers(dest="target", metavar="TARGET")
    targets.required = True
    _add_sim(targets)
    _add_real(targets)
    _add_speed(targets)


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _sim(args: argparse.Namespace) -> int:
    overrides: dict[str, Any] = {
        k: v
        for k, v in {
            "seeds": _int("seeds", args.seeds),
            "jobs": _int("jobs", args.jobs),
            "baseline_steps": _int("baseline-steps", args.baseline_steps),
            "supervisor_steps": _int("supervisor-steps", args.supervisor_steps),
            "eval_laps": _int("laps", args.laps),
            "select_rounds": _int("select-rounds", args.select_rounds, minimum=0),
            "select_laps": _int("select-laps", args.select_laps),
        }.items()
        if v is not None
    }
    if args.noise_final is not None:
        overrides["exploration_noise_final"] = noise_final_option(args.noise_final)
    overrides["maps"] = tuple(m.lower() for m in (args.maps or PAPER_MAPS))
    overrides["kernel_profile"] = args.kernel_profile
    overrides["shared_dir"] = args.shared
    overrides["log_format"] = args.log_format
    config = StudyConfig.quick_version(**overrides) if args.quick else StudyConfig(**overrides)
    backend = backend_from_args(args, config.jobs)
    result = run_study(config, args.out, force=args.force, log=_log, backend=backend)
    return _finish(args, result, "study")


def _finish(args: argparse.Namespace, result: dict, study: str, runs: str = "run(s)", count_runs: bool = True) -> int:
    """What every study prints at its end (one JSON object with --json) and its exit status: 1 when a
    run failed. ``count_runs``: the JSON's run count (not the real-car study's, whose results are per
    agent and schedule)."""
    if args.json:
        out = {"report": str(result["report"]), "wall_s": result["wall_s"]}
        if count_runs:
            out["runs"] = len(result["results"])
        out["failed"] = len(result["failed"])
        print(json.dumps(out))
    else:
        failed = f"; {len(result['failed'])} {runs} failed (see results.json)" if result["failed"] else ""
        print(f"{study} done in {result['wall_s']:.0f} s; report: {result['report']}{failed}")
    return 1 if result["failed"] else 0


def _real(args: argparse.Namespace) -> int:
    overrides = {k: v for k, v in {
        "baseline_steps": args.baseline_steps, "train_laps": args.train_laps, "test_laps": args.test_laps,
        "schedules": tuple(args.schedules) if args.schedules else None,
        "updates_per_tick": args.updates_per_tick, "range_scale": args.range_scale,
    }.items() if v is not None}
    overrides.update(mode=args.mode, kernel_profile=args.kernel_profile, seed=int_option("seed", args.seed, minimum=0),
                     simulated_clock=bool(args.simulated_clock), log_format=args.log_format)
    config = RealStudyConfig.quick_version(**overrides) if args.quick else RealStudyConfig(**overrides)
    backend = backend_from_args(args, _int("jobs", args.jobs) or 1)
    result = run_real_study(config, args.out, force=args.force, log=_log, backend=backend)
    return _finish(args, result, "real-car study", runs="agent run(s)", count_runs=False)


def _speed(args: argparse.Namespace) -> int:
    overrides: dict[str, Any] = {k: v for k, v in {
        "seeds": _int("seeds", args.seeds),
        "jobs": _int("jobs", args.jobs),
        "supervisor_steps": _int("supervisor-steps", args.supervisor_steps),
        "baseline_steps": _int("baseline-steps", args.baseline_steps),
        "eval_laps": _int("laps", args.laps),
        "speeds": _int("speeds", args.speeds),
        "kernel_modes": _int("modes", args.modes),
        "select_rounds": _int("select-rounds", args.select_rounds, minimum=0),
        "max_speed": positive_float_option("max-speed", args.max_speed),
        "kernel_cells_per_metre": positive_float_option("cells-per-metre", args.cells_per_metre),
        "mu": positive_float_option("mu", args.mu),
        "progress_reward": non_negative_float_option("progress-reward", args.progress_reward),
        "step_cost": non_negative_float_option("step-cost", args.step_cost),
    }.items() if v is not None}
    if args.maps:
        overrides["maps"] = tuple(args.maps)
    if args.methods:
        overrides["methods"] = tuple(dict.fromkeys(args.methods))
    overrides["shared_dir"] = args.shared
    config = SpeedStudyConfig.quick_version(**overrides) if args.quick else SpeedStudyConfig(**overrides)
    backend = backend_from_args(args, config.jobs)
    result = run_speed_study(config, args.out, force=args.force, log=_log, backend=backend)
    return _finish(args, result, "speed study")

