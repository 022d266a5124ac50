"""Continuous online training at 10 Hz in real time: tick latency, updates per tick, deadlines.

    python benchmarks/bench_online.py [--json] [--seconds 60] [--mode thread|interleaved] [--compare]

The same as `supsafe bench online`; see supsafe/bench/online.py for the protocol.
"""

import argparse
import json

from supsafe.bench import online


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    online.add_arguments(parser)
    args = parser.parse_args()
    figures = online.run(args)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>32}: {value}")


if __name__ == "__main__":
    main()
