"""How long loading a kernel file takes (median of several loads in this process): what every command
that is given a kernel, or finds one in the cache, pays before it starts. A speed kernel's load
regenerates its successor table (sampling the dynamics and projecting), which is most of it.

    PYTHONPATH=python:build/python python benchmarks/bench_kernel_load.py FILE MAP [--repeats 3] [--json]

FILE: a kernel file (`supsafe kernel build MAP -o FILE ...`); MAP: the map it was built for.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from supsafe.safety.kernel import load_kernel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kernel")
    ap.add_argument("map")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    times = []
    for _ in range(max(1, args.repeats)):
        started = time.perf_counter()
        kernel = load_kernel(args.kernel, args.map)
        times.append(time.perf_counter() - started)
        del kernel
    result = {"kernel": args.kernel, "map": args.map, "load_s": times, "median_s": statistics.median(times)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"load {args.kernel}: median {result['median_s']:.2f} s over {len(times)} loads "
              f"({', '.join(f'{t:.2f}' for t in times)})")


if __name__ == "__main__":
    main()
