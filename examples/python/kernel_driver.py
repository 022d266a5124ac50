"""The Python twin of examples/cpp/kernel_driver.cpp: load a map and a kernel file, then run the
supervisor in a fixed-rate loop over recorded scans and poses.

    python examples/python/kernel_driver.py MAP.yaml RECORDING.csv [--kernel FILE] [--build paper|robust]
                                            [--rate HZ] [--speed M_S] [--agent recorded|gap] [--check]

Same arguments and output as the C++ driver (see there); --check exits 1 unless every recorded
decision is reproduced, and 2 when the kernel is of another profile than the one the bundle says
the recording was made with (``kernel_profile`` in MAP.grid.json): it could not reproduce them.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from supsafe import _core
from supsafe.errors import SupsafeError
from supsafe.online.recording import bundle_kernel_profile, kernel_profile_of, load_recording
from supsafe.safety.kernel import kernel_params
from supsafe.track.maps import load_map


def gap_steer(obs: np.ndarray) -> float:
    """Toward the longest observed beam (spread over 4.7 rad), clipped to ±0.4 rad."""
    if obs.size == 0:
        return 0.0
    angle = -2.35 + 4.7 * int(np.argmax(obs)) / (obs.size - 1) if obs.size > 1 else 0.0
    return float(np.clip(angle, -0.4, 0.4))


def refuse_profile(recorded: str, kernel: str) -> int:
    """--check with a kernel of another profile: its decisions differ by design, not by a bug."""
    print(f"kernel_driver: the recording was made with the {recorded} kernel; {kernel} would not reproduce it",
          file=sys.stderr)
    return 2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("map_yaml")
    ap.add_argument("recording")
    ap.add_argument("--kernel")
    ap.add_argument("--build", choices=("paper", "robust"))
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--speed", type=float, default=2.0)
    ap.add_argument("--agent", choices=("recorded", "gap"), default="recorded")
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    if not args.kernel and not args.build:
        ap.error("give --kernel FILE and/or --build PROFILE")
    if args.check and args.agent != "recorded":
        ap.error("--check reproduces the recorded decisions: it needs --agent recorded")

    try:
        recorded = bundle_kernel_profile(args.map_yaml) if args.check else None
    except SupsafeError as exc:
        print(f"kernel_driver: {exc}", file=sys.stderr)
        return 2
    loading = bool(args.kernel and Path(args.kernel).is_file())
    if recorded and not loading and args.build != recorded:  # refused before the build, not after it
        return refuse_profile(recorded, f"--build {args.build}")

    track = load_map(args.map_yaml, require_centerline=True)
    if loading:
        kernel = _core.ViabilityKernel.load(args.kernel, track.grid)
        print(f"kernel: loaded {args.kernel}")
        profile = kernel_profile_of(kernel.params)
        if recorded and profile != recorded:
            what = "custom parameters" if profile == "custom" else f"{profile} profile"
            return refuse_profile(recorded, f"the kernel {args.kernel} ({what})")
    elif args.build:
        kernel = _core.ViabilityKernel.build(track.grid, kernel_params(args.build))
        print(f"kernel: built ({args.build} profile) in {kernel.stats['build_seconds']:.2f} s")
        if args.kernel:
            kernel.save(args.kernel)
    else:
        print(f"kernel_driver: {args.kernel}: kernel file not found (give --build PROFILE to build it)",
              file=sys.stderr)
        return 2
    supervisor = _core.Supervisor(kernel, track.centerline)
    rec = load_recording(args.recording)
    n = len(rec["tick"])
    print(f"map {args.map_yaml}: {track.grid.nx} x {track.grid.ny} cells at {track.grid.resolution:.3f} m, "
          f"hash {int(track.grid.hash):016x}; {n} recorded ticks")
    states = np.stack([rec[c] for c in ("x", "y", "steer", "speed", "yaw", "yaw_rate", "slip")], axis=1)
    latency = np.empty(n)
    interventions = stops = mismatches = 0
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    nxt = time.perf_counter()
    for k in range(n):
        if period:
            time.sleep(max(0.0, nxt - time.perf_counter()))
        proposal = gap_steer(rec["obs"][k]) if args.agent == "gap" else float(rec["agent_steer"][k])
        if args.check:
            supervisor.pending_steer = float(rec["pending_steer"][k])
        t0 = time.perf_counter()
        d = supervisor.supervise(states[k], proposal, args.speed)
        latency[k] = (time.perf_counter() - t0) * 1e6
        interventions += d.status == _core.SupervisorStatus.INTERVENED
        stops += d.status == _core.SupervisorStatus.NO_SAFE_ACTION
        if args.check and ((d.steer, d.speed) != (rec["applied_steer"][k], rec["applied_speed"][k])
                           or bool(d.intervened) != bool(rec["intervened"][k])):
            mismatches += 1
        nxt += period
    rate = f"{args.rate:g} Hz" if period else "full speed"
    print(f"{n} ticks at {rate}: {interventions} interventions, {stops} stops; supervise() p50 "
          f"{np.percentile(latency, 50):.2f} us, p99 {np.percentile(latency, 99):.2f} us, max {latency.max():.2f} us")
    if args.check:
        print(f"decisions equal to the recorded ones: {n - mismatches} / {n}")
        return 0 if mismatches == 0 else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
