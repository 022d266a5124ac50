"""The steering × speed kernel (issue 12): build time and peak memory, what each speed bin covers,
the audit, and the supervisor's latency with speed modes, next to the constant-speed kernel built in
the same process.

    PYTHONPATH=python:build/python python3 benchmarks/bench_speed_kernel.py MAP [MAP ...]
        [--max-speed 3] [--speeds N] [--modes 9] [--cells-per-metre 40] [--mu MU]
        [--samples 100000] [--calls 20000] [--threads 2] [--json OUT]

MAP is a map yaml or a shipped map name (lab17, lab65) or a paper track (aut, esp, gbr, mco from
../shared/maps). Per map and kernel it prints: the build's wall time, the process's peak RSS after
it (monotone: the constant-speed kernel is built first), the file size, per speed bin the share of
K⁰ poses where some steering bin is safe, the audit's violations, and the supervisor check's
median / p99 latency on states sampled from the kernel with random agent actions (C++, GIL released).
Targets (issue 12): audit 0 violations; MCO up to 6 m/s in <= 60 s and <= 6 GB; check median <= 2 us,
p99 <= 10 us.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from supsafe import _core
from supsafe.safety.kernel import build_kernel, kernel_params
from supsafe.track.maps import load_map

REPO = Path(__file__).resolve().parents[1]
PAPER = {n: REPO.parent / "shared" / "maps" / n / f"{n}.yaml" for n in ("aut", "esp", "gbr", "mco")}


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _bin_shares(kernel) -> list[float]:
    drivable = kernel.drivable_array()
    total = max(1, int(drivable.sum()))
    shares = []
    for b in range(kernel.speed_bins):
        some = np.zeros_like(drivable)
        for s in range(kernel.steer_bins):
            some |= kernel.safe_array(steer_bin=s, speed_bin=b)
        shares.append(round(float(some.sum()) / total, 3))
    return shares


def _latency(kernel, track, calls: int, seed: int) -> dict:
    """Supervisor check timing on states inside the kernel (position, heading, steering and speed
    inside a safe cell's bins) with uniformly random agent actions."""
    rng = np.random.default_rng(seed)
    p = kernel.params
    safe = np.argwhere(np.stack([kernel.safe_array(steer_bin=a % kernel.steer_bins, speed_bin=a // kernel.steer_bins)
                                 for a in range(kernel.actuator_bins)], axis=3))
    if len(safe) == 0:
        return {}
    pick = safe[rng.integers(0, len(safe), 500)]
    ox, oy, oyaw = kernel.origin
    states, actions = [], []
    for i, j, h, a in pick:
        s, b = a % kernel.steer_bins, a // kernel.steer_bins
        mx, my = (i + rng.random()) * kernel.cell_size, (j + rng.random()) * kernel.cell_size
        yaw = kernel.heading_center(int(h)) + (rng.random() - 0.5) * 2 * math.pi / kernel.headings
        lo, hi = p.speed_bin_bounds(int(b))
        speed = lo + (hi - lo) * rng.random() if p.speeds > 1 else p.speed
        steer = p.steer_level(int(s)) if kernel.steer_bins > 1 else 0.0
        x = ox + math.cos(oyaw) * mx - math.sin(oyaw) * my
        y = oy + math.sin(oyaw) * mx + math.cos(oyaw) * my
        states.append([x, y, steer, speed, yaw % (2 * math.pi), 0.0, 0.0])
        agent_speed = rng.uniform(0.0, p.speed) if p.speeds > 1 else p.speed
        actions.append([rng.uniform(-p.max_steer, p.max_steer), agent_speed, steer])
    sup = _core.Supervisor(kernel, track.centerline)
    out = _core.time_supervisor(sup, np.array(states), np.array(actions), calls)
    return {k: out[k] for k in ("median_us", "p99_us", "intervened", "calls")}


def _run(track, label: str, params, args) -> dict:
    t = time.perf_counter()
    kernel = build_kernel(track, params=params, threads=args.threads, table_cache=None)  # cold: table generated
    wall = time.perf_counter() - t
    rss = _peak_rss_mb()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "k.kernel")
        kernel.save(path)
        size = os.path.getsize(path)
    audit = kernel.audit(track.grid, samples=args.samples, threads=args.threads) if args.samples else None
    row = {
        "kernel": label,
        "build_s": round(wall, 2),
        "table_s": round(kernel.stats["table_seconds"], 2),
        "peak_rss_mb": round(rss),
        "file_mb": round(size / 1e6, 2),
        "safe_fraction": round(kernel.stats["safe_fraction"], 3),
        "speed_bin_shares": _bin_shares(kernel),
        "audit_violations": None if audit is None else audit["violations"],
        "audit_samples": None if audit is None else audit["samples"],
    }
    if track.centerline is not None and args.calls:
        row.update({f"check_{k}": v for k, v in _latency(kernel, track, args.calls, 0).items()})
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("maps", nargs="+")
    ap.add_argument("--max-speed", type=float, default=3.0)
    ap.add_argument("--speeds", type=int, default=None, help="default: one level per 0.5 m/s")
    ap.add_argument("--modes", type=int, default=9)
    ap.add_argument("--cells-per-metre", type=float, default=40.0)
    ap.add_argument("--mu", type=float, default=None)
    ap.add_argument("--samples", type=int, default=100000)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    speeds = args.speeds or max(2, round(args.max_speed / 0.5))
    rows = []
    for name in args.maps:
        track = load_map(PAPER.get(name, name))
        common = dict(modes=args.modes, cells_per_metre=args.cells_per_metre, mu=args.mu)
        for label, params in (
            ("constant 2 m/s", kernel_params("robust", **common)),
            (f"speed modes to {args.max_speed:g} m/s ({speeds} levels)",
             kernel_params("robust", speeds=speeds, speed=args.max_speed, **common)),
        ):
            row = {"map": name, **_run(track, label, params, args)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
