"""`supsafe sweep SPEC.yaml --out DIR`: a grid of training runs (maps × seeds × methods × options)
on the local pool or a Ray cluster; resumable (a second call skips the finished runs)."""

from __future__ import annotations

import argparse
import json
import sys

from ..studies.sweep import load_sweep_spec, run_sweep
from .backend_options import add_backend_options, backend_from_args
from .options import add_force, add_json, add_out
from .options import optional_int_option as _int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="a grid of training runs from a yaml spec (maps x seeds x methods x options), locally or on Ray",
        description="Trains and tests every run of the grid in SPEC (maps, seeds, methods, options, grid: see "
        "docs/scaling.md), each into DIR/runs/<name> with a row in DIR/results.json as soon as it ends, and "
        "writes DIR/summary.md. A second call on the same DIR skips the finished runs (--force redoes them); a "
        "failed run is reported and the others go on.",
    )
    p.add_argument("spec", metavar="SPEC.yaml", help="the sweep spec (yaml)")
    add_out(p, "output directory")
    p.add_argument("--jobs", default=None, metavar="N",
                   help="worker processes, or the CPUs of a local Ray cluster (default: the CPU count)")
    p.add_argument("--shared", default=None, metavar="DIR",
                   help="directory holding maps/ for the paper's maps (default: <repo>/../shared)")
    add_backend_options(p)
    add_force(p)
    add_json(p)
    p.set_defaults(func=_sweep)


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _sweep(args: argparse.Namespace) -> int:
    spec = load_sweep_spec(args.spec)
    backend = backend_from_args(args, _int("jobs", args.jobs))
    result = run_sweep(spec, args.out, force=args.force, log=_log, backend=backend, shared_dir=args.shared)
    if args.json:
        print(json.dumps({"summary": str(result["summary"]), "wall_s": result["wall_s"], "runs": len(result["results"]),
                          "ran": result["ran"], "reused": result["reused"], "failed": len(result["failed"])}))
    else:
        failed = f"; {len(result['failed'])} run(s) failed" if result["failed"] else ""
        print(f"sweep done in {result['wall_s']:.0f} s: {len(result['results'])} run(s){failed}; "
              f"summary: {result['summary']}")
    return 1 if result["failed"] else 0
