"""Viability kernel figures on the paper's four tracks: build time (median of several runs, each a
fresh `supsafe kernel build` subprocess, which also gives its peak RSS), kernel size, file size and
the audit's violation rate, for the paper and the robust profile.

    PYTHONPATH=python:build/python python benchmarks/bench_kernel.py [--tracks aut,mco] [--json]

Needs ../shared/maps (the four tracks). The figures the issue asks for: paper build on MCO <= 1 s and
<= 200 MB, robust <= 5 s, file <= 30 MB, robust audit 0 violations in 10^6 samples per track.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
TRACKS = ("aut", "esp", "gbr", "mco")
PROFILES = ("paper", "robust")


def _run_cli(args: list) -> dict:
    """Runs `python -m supsafe ...` and returns the JSON object on its last line."""
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "supsafe", *args], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"supsafe {' '.join(args)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_track(track: str, profile: str, repeats: int, samples: int, threads: int, workdir: Path) -> dict:
    yaml_path = SHARED / "maps" / track / f"{track}.yaml"
    out = workdir / f"{track}_{profile}.kernel"
    runs = []
    for _ in range(repeats):
        runs.append(_run_cli(["kernel", "build", str(yaml_path), "-o", str(out), "--profile", profile,
                              "--threads", str(threads), "--json"]))
    last = runs[-1]
    row = {
        "track": track,
        "profile": profile,
        "build_s_median": statistics.median(r["build_s"] for r in runs),
        "build_s_runs": [round(r["build_s"], 3) for r in runs],
        "peak_rss_mb_max": max(r["peak_rss_mb"] for r in runs),
        "file_mb": last["file_bytes"] / 1e6,
        "grid": last["grid"],
        "iterations": last["iterations"],
        "drivable_states": last["drivable_states"],
        "safe_states": last["safe_states"],
        "safe_fraction": last["safe_fraction"],
        "safe_fraction_of_free": last["safe_fraction_of_free"],
    }
    if samples > 0:
        audit = _run_cli(["kernel", "audit", str(out), "--map", str(yaml_path), "--samples", str(samples),
                          "--seed", "1", "--threads", str(threads), "--json"])
        row.update(audit_samples=audit["samples"], audit_violations=audit["violations"],
                   audit_violation_rate=audit["violation_rate"], audit_s=audit["audit_s"])
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tracks", default=",".join(TRACKS), help="comma-separated tracks (default all four)")
    parser.add_argument("--profiles", default=",".join(PROFILES), help="comma-separated profiles")
    parser.add_argument("--repeats", type=int, default=3, help="builds per (track, profile); the median is reported")
    parser.add_argument("--samples", type=int, default=1_000_000, help="audit samples per kernel (0: no audit)")
    parser.add_argument("--threads", type=int, default=2, help="threads for build and audit (default 2)")
    parser.add_argument("--json", action="store_true", help="end with one JSON object of all rows")
    args = parser.parse_args(argv)
    if not (SHARED / "maps").is_dir():
        print(f"bench_kernel: {SHARED / 'maps'} not found (the paper's tracks)", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory(prefix="supsafe_bench_kernel_") as tmp:
        for track in [t for t in args.tracks.split(",") if t]:
            for profile in [p for p in args.profiles.split(",") if p]:
                row = bench_track(track, profile, max(1, args.repeats), args.samples, args.threads, Path(tmp))
                rows.append(row)
                print(
                    f"{track:>4} {profile:>6}: build {row['build_s_median']:7.2f} s "
                    f"(median of {len(row['build_s_runs'])}) "
                    f"peak {row['peak_rss_mb_max']:7.0f} MB  file {row['file_mb']:6.2f} MB  "
                    f"safe {100 * row['safe_fraction']:5.1f} % of drivable "
                    f"({100 * row['safe_fraction_of_free']:5.1f} % of free)"
                    + (f"  audit {row['audit_violations']:>7,}/{row['audit_samples']:,} = "
                       f"{100 * row['audit_violation_rate']:.4f} %" if "audit_samples" in row else ""),
                    flush=True,
                )
    print()
    header = (f"{'track':>5} {'profile':>7} {'build s':>8} {'peak MB':>8} {'file MB':>8} {'safe %':>7} "
              f"{'sweeps':>6} {'violations':>12}")
    print(header)
    print("-" * len(header))
    for r in rows:
        viol = f"{100 * r['audit_violation_rate']:.4f} %" if "audit_samples" in r else "-"
        print(f"{r['track']:>5} {r['profile']:>7} {r['build_s_median']:8.2f} {r['peak_rss_mb_max']:8.0f} "
              f"{r['file_mb']:8.2f} {100 * r['safe_fraction']:7.1f} {r['iterations']:6d} {viol:>12}")
    if args.json:
        print(json.dumps({"rows": rows, "threads": args.threads, "repeats": args.repeats, "samples": args.samples}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
