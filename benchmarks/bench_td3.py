"""TD3 throughput beside stable-baselines3: env steps/s with one update per step.

    python benchmarks/bench_td3.py [--json] [--steps 2000] [--repeats 3] [--env auto]

The same as `supsafe bench td3`; see supsafe/bench/td3.py for the protocol.
"""

import sys

from supsafe.cli.main import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", "td3", *sys.argv[1:]]))
