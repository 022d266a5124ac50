"""Entry point of the `supsafe` command: builds the parser from the sub-command modules and turns any
error into one line on stderr and exit status 2 (never a traceback). Every parser is a
CommandParser (options.py): usage errors are one line too."""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from .options import CommandParser

# Sub-command groups, each a module in this package exposing register(subparsers).
_GROUPS = ("demo", "kernel", "map", "bench", "sim", "soak", "train", "reproduce", "ros2")


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog="supsafe",
        description="supsafe: a viability-kernel safety supervisor for online RL on F1Tenth cars.",
    )
    parser.add_argument("--version", action="version", version=f"supsafe {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _GROUPS:
        try:
            module = importlib.import_module(f"supsafe.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"supsafe.cli.{name}":
                continue  # group not present in this build
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed in one line)
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("supsafe: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI contract: one line, no traceback
        print(f"supsafe: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
