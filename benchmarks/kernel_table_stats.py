"""What one robust transition costs the kernel build, from the successor table alone (it depends on
the parameters, not on the map): endpoint cells and footprint-check cells per (heading, steering
bin, sub-cell, mode) entry, and how the checks of a state's modes overlap — all of them, adjacent
modes, and their union (what reading every mode's checks at once would have to cover).

    PYTHONPATH=python:build/python python benchmarks/kernel_table_stats.py [--profile robust] [--json]

The table is taken from a kernel of the small shipped map lab17 (built once, then cached).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from supsafe.safety.kernel_cache import get_kernel
from supsafe.track.maps import load_map


def table_stats(profile: str) -> dict:
    kernel, _ = get_kernel(load_map("lab17"), profile=profile)
    t = kernel.successor_table()
    es, cs = t["endpoint_start"], t["check_start"]
    checks = t["checks"]
    nh, ns, nu, nm = t["headings"], t["steer_bins"], t["sub_cells"], t["modes"]
    entries = nh * ns * nu * nm
    endpoint_cells = np.diff(es.astype(np.int64))
    check_cells = np.diff(cs.astype(np.int64))
    union_ratio, common_ratio, adjacent_overlap = [], [], []
    for state in range(nh * ns * nu):  # (h, s, u): its modes are entries state * nm .. + nm - 1
        sets = [set(map(tuple, checks[cs[e] : cs[e + 1]].tolist())) for e in range(state * nm, (state + 1) * nm)]
        mean = np.mean([len(x) for x in sets])
        if mean == 0:
            continue
        union_ratio.append(len(set.union(*sets)) / mean)
        common_ratio.append(len(set.intersection(*sets)) / mean)
        adjacent_overlap.extend(len(a & b) / len(a) for a, b in zip(sets, sets[1:]) if a)
    return {
        "profile": profile,
        "entries": int(entries),
        "endpoint_cells_per_entry": float(endpoint_cells.mean()),
        "check_cells_per_entry": float(check_cells.mean()),
        "union_over_modes_ratio": float(np.mean(union_ratio)) if union_ratio else 0.0,
        "common_to_all_modes_ratio": float(np.mean(common_ratio)) if common_ratio else 0.0,
        "adjacent_mode_overlap": float(np.mean(adjacent_overlap)) if adjacent_overlap else 0.0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--profile", default="robust", help="robust (default) or paper")
    ap.add_argument("--json", action="store_true", help="end with one JSON object")
    args = ap.parse_args()
    s = table_stats(args.profile)
    print(f"{s['profile']} successor table: {s['entries']} entries")
    print(f"  endpoint cells per entry        {s['endpoint_cells_per_entry']:8.1f}")
    print(f"  footprint-check cells per entry {s['check_cells_per_entry']:8.1f}")
    print(f"  checks of a state's modes: union {s['union_over_modes_ratio']:.2f}x one mode's, "
          f"common to all {100 * s['common_to_all_modes_ratio']:.0f} %, "
          f"adjacent modes share {100 * s['adjacent_mode_overlap']:.0f} %")
    if args.json:
        print(json.dumps(s))


if __name__ == "__main__":
    main()
