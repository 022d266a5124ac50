"""`supsafe bench NAME [--json]`: measured figures; the last line with --json is one JSON object (full
precision), the human output rounds each figure (cli/format.figure)."""

from __future__ import annotations

import argparse
import importlib
import json

from . import format as fmt
from .options import add_json

# name -> module under supsafe.bench providing add_arguments(parser) and run(args) -> dict
_BENCHES = {
    "supervisor": "Supervisor check latency from C++ and from Python",
    "env": "Simulator and gymnasium environment throughput",
    "td3": "TD3 training throughput beside stable-baselines3",
    "online": "Continuous online-training schedule at 10 Hz",
}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bench", help="run a benchmark and print its figures")
    benches = parser.add_subparsers(dest="bench", metavar="NAME")
    benches.required = True
    for name, help_text in _BENCHES.items():
        try:
            module = importlib.import_module(f"supsafe.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"supsafe.bench.{name}":
                continue
            raise
        p = benches.add_parser(name, help=help_text)
        add_json(p)
        module.add_arguments(p)
        p.set_defaults(func=lambda args, m=module: _run(m, args))


def _run(module, args: argparse.Namespace) -> int:
    figures = module.run(args)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>32}: {fmt.figure(value)}")
    return 0
