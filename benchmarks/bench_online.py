"""Continuous online training at 10 Hz in real time: tick latency, updates per tick, deadlines.

    python benchmarks/bench_online.py [--json] [--seconds 60] [--mode interleaved|thread|process] [--compare]

The same as `supsafe bench online`; see supsafe/bench/online.py for the protocol.
"""

import sys

from supsafe.cli.main import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", "online", *sys.argv[1:]]))
