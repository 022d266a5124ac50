"""Entry point of the `supsafe` command: builds the parser from the sub-command modules and turns any
error into one line on stderr and exit status 2 (never a traceback). Every parser is a
CommandParser (options.py): usage errors are one line too."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from .. import __version__
from ..errors import SupsafeWarning
from .options import CommandParser

# Sub-command groups, each a module in this package exposing register(subparsers).
_GROUPS = ("demo", "kernel", "map", "bench", "sim", "soak", "faults", "train", "reproduce", "sweep", "ros2", "bag")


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


class _OneLineWarnings:
    """Warnings as one line each on stderr (Python's own format adds the file, line and source), and
    each text once per command: a map is loaded several times by one command."""

    def __init__(self) -> None:
        self.seen: set = set()

    def __call__(self, message, category, filename, lineno, file=None, line=None) -> None:
        text = str(message) if issubclass(category, SupsafeWarning) else f"{category.__name__}: {message}"
        if text not in self.seen:
            self.seen.add(text)
            print(f"supsafe: warning: {text}", file=sys.stderr if file is None else file, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed in one line)
        return exc.code if isinstance(exc.code, int) else 2
    with warnings.catch_warnings():
        warnings.simplefilter("always", SupsafeWarning)  # a warning, never an error; _OneLineWarnings drops repeats
        warnings.showwarning = _OneLineWarnings()
        return _run(args)


def _run(args: argparse.Namespace) -> int:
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
