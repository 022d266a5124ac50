"""The vehicle model's cost per physics step: `PYTHONPATH=python:build/python python3 benchmarks/bench_vehicle.py
[--repeats N] [--json]`.

One step is the inner loop of every supervisor check (10 RK4 steps for the check of an action, 30 for a
mode's transition) and of the kernel's successor-table sampling, so its cost is most of the check's
latency. Timed through `Vehicle.rollout` (the loop runs in C++ without the GIL) in rollouts of 5,000
steps from a fresh state, so the Python call and the output array are a small part: the median over
repeats of nanoseconds per step, for the dynamic model (3 m/s, steering swept over ±0.4 rad), the
kinematic model (0.3 m/s) and Euler. Compare builds by running this with each build's PYTHONPATH
(docs/results.md, "The vehicle model's step").
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from supsafe import _core

STEPS = 5000
ROLLOUTS = 40


def _commands(speed: float) -> np.ndarray:
    t = np.arange(STEPS) * 0.01
    return np.column_stack([0.4 * np.sin(2.0 * t), np.full(STEPS, speed)])


def _ns_per_step(integrator: str, speed: float, repeats: int) -> float:
    car = _core.Vehicle(_core.VehicleParams(), getattr(_core.Integrator, integrator), 0.01, 2)
    start = np.zeros(7)
    start[3] = speed
    commands = _commands(speed)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(ROLLOUTS):
            car.reset(start)
            car.rollout(commands)
        times.append((time.perf_counter() - t0) / (ROLLOUTS * STEPS) * 1e9)
    return float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {
        "dynamic_rk4_ns": _ns_per_step("RK4", 3.0, args.repeats),
        "kinematic_rk4_ns": _ns_per_step("RK4", 0.3, args.repeats),
        "dynamic_euler_ns": _ns_per_step("Euler", 3.0, args.repeats),
        "steps_per_rollout": STEPS,
        "repeats": args.repeats,
    }
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key:>20}: {value:.1f}" if isinstance(value, float) else f"{key:>20}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
