"""TD3 throughput beside stable-baselines3: env steps/s with one update per step.

    python benchmarks/bench_td3.py [--json] [--steps 2000] [--repeats 3] [--env auto]

The same as `supsafe bench td3`; see supsafe/bench/td3.py for the protocol.
"""

import argparse
import json

from supsafe.bench import td3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    td3.add_arguments(parser)
    args = parser.parse_args()
    figures = td3.run(args)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>32}: {value}")


if __name__ == "__main__":
    main()
