"""Supervisor check latency from C++ and Python: `python benchmarks/bench_supervisor.py [--json]`
(the same as `supsafe bench supervisor`)."""

import sys

from supsafe.cli.main import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", "supervisor", *sys.argv[1:]]))
