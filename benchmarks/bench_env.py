"""Simulator and gymnasium environment throughput: `python benchmarks/bench_env.py [--json]`
(the same as `supsafe bench env`)."""

import sys

from supsafe.cli.main import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", "env", *sys.argv[1:]]))
