"""Entry point of the `supsafe` command: builds the parser from the sub-command modules and turns any
error into one line on stderr and exit status 2 (never a traceback)."""

from __future__ import annotations

import argparse
import importlib
import sys

# Sub-command groups, each a module in this package exposing register(subparsers).
_GROUPS = ("demo", "kernel", "map", "bench", "sim", "train", "reproduce", "ros2")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="supsafe",
        description="supsafe: a viability-kernel safety supervisor for online RL on F1Tenth cars.",
    )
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
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("supsafe: interrupted", file=sys.stderr)
        return 130
    except (Exception,) as exc:  # noqa: BLE001 - the CLI contract: one line, no traceback
        print(f"supsafe: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
