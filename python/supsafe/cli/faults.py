"""`supsafe faults`: inject faults into the online loop (:mod:`supsafe.online.faults`) and check that the
car ends supervised or stopped, that no unsupervised command goes out and that no transition is lost.
Exit status 1 when a scenario failed."""

from __future__ import annotations

import argparse
import json

from ..online.faults import SCENARIOS, default_setup, run_scenarios
from .options import add_json, add_seed, int_option


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "faults", help="inject faults into the online loop and check the car stays safe",
        description="Each scenario drives the supervised online trainer through the message bridge over a "
                    "simulated car on a simulated clock (lab17), injects one fault and checks that every command "
                    "is the supervisor's, that the car ends supervised or stopped within the watchdog's 0.2 s, and "
                    "that every transition up to the fault is in the replay buffer. Exit status 1 when one failed.")
    parser.add_argument("--scenario", action="append", choices=list(SCENARIOS), metavar="NAME",
                        help=f"run only this scenario (repeatable; default: all of {', '.join(SCENARIOS)})")
    add_seed(parser)
    add_json(parser)
    parser.set_defaults(func=_faults)


def _faults(args: argparse.Namespace) -> int:
    seed = int_option("seed", args.seed, minimum=0)
    result = run_scenarios(args.scenario, setup=default_setup(seed))
    for r in result["scenarios"]:
        status = "ok  " if r["passed"] else "FAIL"
        stop = r.get("time_to_stop_s")
        what = f"ends {r.get('ends', '?')}" + (f" ({stop:.2f} s after the fault)" if stop is not None else "")
        tail = "" if r["passed"] else ": " + "; ".join(r["problems"])
        print(f"{status} {r['name']}: {r['description']}; {what}, "
              f"{r.get('unsupervised_commands', '?')} unsupervised command(s){tail}")
    if args.json:
        print(json.dumps(result, default=float))
    return 1 if result["failed"] else 0
