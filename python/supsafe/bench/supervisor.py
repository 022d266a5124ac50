"""Supervisor check latency: from C++ (each of 10⁶ supervise() calls timed in C++, GIL released)
and from Python (each call through the binding timed with perf_counter_ns). Inputs are car states
near the default map's centerline with random heading errors and random agent steering, so the
fallback branches are exercised as well as the plain check."""

from __future__ import annotations

import argparse
import time

import numpy as np

from .. import _core
from ..maps import DEFAULT_MAP, load_map


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--map", default=DEFAULT_MAP, help="shipped map name or map yaml (default: %(default)s)")
    parser.add_argument("--profile", choices=("robust", "paper"), default="robust")
    parser.add_argument("--calls", type=int, default=1_000_000, help="C++ calls timed (default: %(default)s)")
    parser.add_argument("--python-calls", type=int, default=100_000, help="Python calls timed")
    parser.add_argument("--seed", type=int, default=0)


def sample_inputs(track, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States [n, 7] near the centerline (lateral ±0.4 m, heading error ±0.4 rad, 2 m/s, random
    steering) and agent actions [n, 2] (steering uniform in ±0.4 rad, 2 m/s)."""
    rng = np.random.default_rng(seed)
    c = track.centerline
    s = rng.uniform(0.0, c.length, n)
    states = np.zeros((n, 7))
    for k in range(n):
        x, y = c.point_at(s[k])
        heading = c.heading_at(s[k])
        lateral = rng.uniform(-0.4, 0.4)
        states[k, 0] = x - lateral * np.sin(heading)
        states[k, 1] = y + lateral * np.cos(heading)
        states[k, 4] = (heading + rng.uniform(-0.4, 0.4)) % (2 * np.pi)
    states[:, 2] = rng.uniform(-0.4, 0.4, n)
    states[:, 3] = 2.0
    actions = np.stack([rng.uniform(-0.4, 0.4, n), np.full(n, 2.0)], axis=1)
    return states, actions


def run(args: argparse.Namespace) -> dict:
    if args.calls <= 0 or args.python_calls <= 0:
        raise ValueError("--calls and --python-calls must be > 0")
    track = load_map(args.map)
    params = _core.KernelParams.robust() if args.profile == "robust" else _core.KernelParams.paper()
    kernel = _core.ViabilityKernel.build(track.grid, params)
    supervisor = _core.Supervisor(kernel, track.centerline)
    states, actions = sample_inputs(track, 4096, args.seed)

    cpp = _core.time_supervisor(supervisor, states, actions, args.calls)

    py_us = np.empty(args.python_calls)
    n = len(states)
    supervise = supervisor.supervise
    clock = time.perf_counter_ns
    for k in range(args.python_calls):
        r = k % n
        state, steer = states[r], actions[r, 0]
        t0 = clock()
        supervise(state, steer, 2.0)
        py_us[k] = (clock() - t0) / 1e3
    return {
        "map": str(args.map),
        "profile": args.profile,
        "cpp_calls": int(cpp["calls"]),
        "cpp_median_us": round(cpp["median_us"], 3),
        "cpp_p99_us": round(cpp["p99_us"], 3),
        "cpp_max_us": round(cpp["max_us"], 3),
        "cpp_intervention_fraction": round(cpp["intervened"] / cpp["calls"], 4),
        "python_calls": args.python_calls,
        "python_median_us": round(float(np.median(py_us)), 3),
        "python_p99_us": round(float(np.percentile(py_us, 99)), 3),
    }
