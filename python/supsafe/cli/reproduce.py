"""`supsafe reproduce sim`: the paper's simulation study. Further targets (`reproduce real`) register
themselves in _TARGETS."""

from __future__ import annotations

import argparse
import json
import sys

from .options import optional_int_option as _int


def _add_sim(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim",
        help="the simulation study: 4 maps x seeds x {baseline, supervisor}, figures and a report",
        description="Trains every agent in parallel worker processes, tests each with the supervisor removed, "
        "and writes OUT/report.md with figures. Reads the paper's maps from <repo>/../shared/maps.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (must not exist)")
    p.add_argument("--maps", nargs="+", default=None, metavar="MAP", help="maps (default: aut esp gbr mco)")
    p.add_argument("--seeds", default=None, help="seeds per map and method (default 3; --quick 2)")
    p.add_argument("--quick", action="store_true", help="a few-minute version of the same pipeline")
    p.add_argument("--jobs", default=None, help="worker processes (default: the CPU count)")
    p.add_argument("--baseline-steps", default=None, help="override the baseline's training steps")
    p.add_argument("--supervisor-steps", default=None, help="override the supervised training steps")
    p.add_argument("--laps", default=None, help="test laps per agent (default 20; --quick 5)")
    p.add_argument("--kernel-profile", default="robust", help="robust (default) or paper")
    p.add_argument("--select-rounds", default=None,
                   help="agent-selection rounds per run, both methods (default 12; 0: test the agent trained last)")
    p.add_argument("--select-laps", default=None, help="validation laps per candidate and round (default 20)")
    p.add_argument("--noise-final", default=None,
                   help="exploration noise std at the end of each run, linear from 0.1 (default 0; 'paper': constant 0.1)")
    p.add_argument("--shared", default=None, metavar="DIR", help="directory holding maps/ (default <repo>/../shared)")
    p.add_argument("--force", action="store_true", help="replace a previous study in DIR")
    p.add_argument("--json", action="store_true", help="end with one JSON object (report path, wall_s)")
    p.set_defaults(func=_sim)


#: reproduce targets: name -> function adding its sub-parser
_TARGETS = {"sim": _add_sim}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("reproduce", help="reproduce the paper's experiments")
    targets = parser.add_subparsers(dest="target", metavar="TARGET")
    targets.required = True
    for add in _TARGETS.values():
        add(targets)


def _sim(args: argparse.Namespace) -> int:
    from ..studies.sim import PAPER_MAPS, StudyConfig, run_study
    from .train import noise_final_option

    overrides = {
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
    config = StudyConfig.quick_version(**overrides) if args.quick else StudyConfig(**overrides)
    result = run_study(config, args.out, force=args.force, log=lambda m: print(m, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps({"report": str(result["report"]), "wall_s": result["wall_s"], "runs": len(result["results"])}))
    else:
        print(f"study done in {result['wall_s']:.0f} s; report: {result['report']}")
    return 0


def _add_real(sub: argparse._SubParsersAction) -> None:
    # `reproduce real`: the real-car study on the reality profile (defined in supsafe.studies.real).
    from ..studies.real import add_cli

    add_cli(sub)


_TARGETS["real"] = _add_real
