"""How long loading a kernel file takes (median of several loads in this process), and the memory a
loaded kernel holds (the process's resident memory after the last load): what every command that is
given a kernel, or finds one in the cache, pays before it starts. A speed kernel's file does not hold
its successor table: without the table cache a load regenerates it (sampling the dynamics and
projecting), which is most of the time; with it (the default of every command), the table is read back.
Both are measured here in the same process: the loads with the table regenerated (no cache), then a
first load with a fresh cache folder (regenerates and writes the table), then the loads that read it,
and the ratio of the two medians. The bits are held dense over the drivable bounding box in every
class, which is most of the memory.

    PYTHONPATH=python:build/python python benchmarks/bench_kernel_load.py FILE MAP [--repeats 3] [--json]

FILE: a kernel file (`supsafe kernel build MAP -o FILE ...`); MAP: the map it was built for.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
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
    repeats = max(1, args.repeats)

    def loads(table_cache, n: int) -> list[float]:
        times = []
        for _ in range(n):
            started = time.perf_counter()
            kernel = load_kernel(args.kernel, args.map, table_cache=table_cache)
            times.append(time.perf_counter() - started)
            del kernel
        return times

    regenerated = loads(None, repeats)
    with tempfile.TemporaryDirectory() as tables:
        first = loads(tables, 1)[0]
        cached = loads(tables, repeats)
        table_files = [os.path.getsize(os.path.join(tables, f)) for f in os.listdir(tables)]
    kernel = load_kernel(args.kernel, args.map, table_cache=None)
    result = {"kernel": args.kernel, "map": args.map, "load_s": regenerated, "median_s": statistics.median(regenerated),
              "first_load_with_cache_s": first, "cached_load_s": cached, "cached_median_s": statistics.median(cached),
              "table_file_mb": sum(table_files) / 1e6,
              "speedup": statistics.median(regenerated) / statistics.median(cached),
              "resident_mb": _resident_mb(), "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    del kernel
    if args.json:
        print(json.dumps(result))
    else:
        print(f"load {args.kernel}: table regenerated: median {result['median_s']:.2f} s over {len(regenerated)} loads "
              f"({', '.join(f'{t:.2f}' for t in regenerated)}); table cache: first load {first:.2f} s (writes "
              f"{result['table_file_mb']:.0f} MB), then median {result['cached_median_s']:.2f} s "
              f"({', '.join(f'{t:.2f}' for t in cached)}), {result['speedup']:.1f}x faster; resident "
              f"{result['resident_mb']:.0f} MB with the kernel loaded, peak {result['peak_rss_mb']:.0f} MB")

if __name__ == "__main__":
    main()
