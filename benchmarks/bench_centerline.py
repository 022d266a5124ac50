"""Centerline extraction against the paper's shipped centerlines:
`PYTHONPATH=python:build/python python3 benchmarks/bench_centerline.py [--shared DIR] [--json]`.

For each paper track the centerline is extracted from the map image alone (the shipped csv is used
only as the reference) and compared as point-to-polyline distances both ways (extracted points to
the shipped polyline and back), widths against the shipped width at the nearest point of the shipped
polyline, and the extraction's wall time. Targets (issue 13): position p95 <= 0.10 m and max <= 0.25 m,
width p95 <= 0.10 m, <= 2 s per map.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from supsafe.track.centerline_extraction import extract_centerline
from supsafe.track.maps import load_map

TRACKS = ("aut", "esp", "gbr", "mco")
TARGETS = {"position_p95": 0.10, "position_max": 0.25, "width_p95": 0.10, "seconds": 2.0}


def nearest_on_polyline(points: np.ndarray, loop: np.ndarray) -> tuple:
    """(distance, segment index, fraction along it) of each point's nearest point on the closed polyline."""
    closed = np.vstack([loop, loop[:1]])
    a, seg = closed[:-1], np.diff(closed, axis=0)
    seg_len2 = np.maximum((seg**2).sum(axis=1), 1e-18)
    dist = np.empty(len(points))
    index = np.empty(len(points), np.int64)
    frac = np.empty(len(points))
    for k, p in enumerate(points):
        t = np.clip(((p - a) * seg).sum(axis=1) / seg_len2, 0.0, 1.0)
        d = np.hypot(*(a + t[:, None] * seg - p).T)
        i = int(np.argmin(d))
        dist[k], index[k], frac[k] = d[i], i, t[i]
    return dist, index, frac


def compare(extracted: np.ndarray, reference: np.ndarray) -> dict:
    d_out, index, frac = nearest_on_polyline(extracted[:, :2], reference[:, :2])
    d_back, _, _ = nearest_on_polyline(reference[:, :2], extracted[:, :2])
    ref_next = np.roll(reference[:, 2:4], -1, axis=0)
    ref_w = (1 - frac)[:, None] * reference[index, 2:4] + frac[:, None] * ref_next[index]
    width_err = np.abs(extracted[:, 2:4] - ref_w).ravel()
    both = np.concatenate([d_out, d_back])
    return {
        "position_p95": float(np.percentile(both, 95)),
        "position_median": float(np.median(both)),
        "position_max": float(both.max()),
        "width_p95": float(np.percentile(width_err, 95)),
        "width_max": float(width_err.max()),
        "width_mean_signed": float(np.mean(extracted[:, 2:4] - ref_w)),
    }


def run(shared: Path) -> dict:
    results = {}
    for track in TRACKS:
        track_map = load_map(shared / "maps" / track / f"{track}.yaml", require_centerline=True)
        t0 = time.perf_counter()
        extracted = extract_centerline(track_map)
        seconds = time.perf_counter() - t0
        figures = compare(extracted, track_map.centerline_array)
        results[track] = {"points": len(extracted), "seconds": seconds, **figures}
    return results


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_shared = Path(__file__).resolve().parents[2] / "shared"
    parser.add_argument("--shared", type=Path, default=default_shared,
                        help=f"folder holding maps/ (default {default_shared})")
    parser.add_argument("--json", action="store_true", help="print the figures as json")
    args = parser.parse_args(argv)
    results = run(args.shared)
    if args.json:
        print(json.dumps({"targets": TARGETS, "tracks": results}, indent=2))
        return 0
    print("track  pts   time[s]  pos p50  pos p95  pos max  width p95  width max  width bias   (metres)")
    ok = True
    for track, r in results.items():
        print(f"{track:5s} {r['points']:5d} {r['seconds']:8.2f} {r['position_median']:8.3f} {r['position_p95']:8.3f} "
              f"{r['position_max']:8.3f} {r['width_p95']:10.3f} {r['width_max']:10.3f} {r['width_mean_signed']:+10.3f}")
        ok &= all(r[k] <= v for k, v in TARGETS.items())
    print(f"targets: position p95 <= {TARGETS['position_p95']} m, max <= {TARGETS['position_max']} m, width p95 <= "
          f"{TARGETS['width_p95']} m, <= {TARGETS['seconds']} s per map: {'all met' if ok else 'NOT all met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
