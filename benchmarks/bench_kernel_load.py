"""How long loading a kernel file takes (median of several loads in this process), and the memory a
loaded kernel holds (the process's resident memory after the last load): what every command that is
given a kernel, or finds one in the cache, pays before it starts. A speed kernel's load regenerates
its successor table (sampling the dynamics and projecting), which is most of the time; its bits are
held dense over the drivable bounding box in every class, which is most of the memory.

    PYTHONPATH=python:build/python python benchmarks/bench_kernel_load.py FILE MAP [--repeats 3] [--json]

FILE: a kernel file (`supsafe kernel build MAP -o FILE ...`); MAP: the map it was built for.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time

from supsafe.safety.kernel import load_kernel


def _resident_mb() -> float:
    """This process's resident memory now [MB] (Linux; NaN elsewhere)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("kernel")
    ap.add_argument("map")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    times = []
    for k in range(max(1, args.repeats)):
        started = time.perf_counter()
        kernel = load_kernel(args.kernel, args.map)
        times.append(time.perf_counter() - started)
        if k + 1 < max(1, args.repeats):
            del kernel
    result = {"kernel": args.kernel, "map": args.map, "load_s": times, "median_s": statistics.median(times),
              "resident_mb": _resident_mb(), "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"load {args.kernel}: median {result['median_s']:.2f} s over {len(times)} loads "
              f"({', '.join(f'{t:.2f}' for t in times)}); resident {result['resident_mb']:.0f} MB with the kernel "
              f"loaded, peak {result['peak_rss_mb']:.0f} MB")


if __name__ == "__main__":
    main()
