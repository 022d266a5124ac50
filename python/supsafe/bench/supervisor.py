"""Supervisor check latency: from C++ (each of 10⁶ supervise() calls timed in C++, GIL released)
and from Python (each call through the binding timed with perf_counter_ns).

Two input sets. *driving* (the headline figures): the decisions of a supervised drive on the map —
a uniformly random agent, every decision applied to the vehicle model for one planner period — so
the mix of plain checks and interventions is the one the supervisor meets in training. *random*:
states scattered near the centerline (lateral ±0.4 m, heading error ±0.4 rad, any steering), many
outside the kernel, where every fallback is tried before a stop: the harsh tail.

With ``--max-speed`` (or a ``--kernel`` of speed modes) the kernel has (steering, speed) modes and
the agent asks for a speed too, uniform in [0, top] in both input sets."""

from __future__ import annotations

import argparse
import time

import numpy as np

from .. import _core
from ..cli.options import (
    add_kernel_options,
    add_map,
    add_modes,
    add_seed,
    add_speed_options,
    kernel_max_speed,
    kernel_settings,
    load_kernel_option,
)
from ..errors import SupsafeError
from ..rl.train_config import speed_kernel_params
from ..safety.kernel import kernel_params
from ..track.maps import DEFAULT_MAP, load_map


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_map(parser, default=DEFAULT_MAP)
    add_kernel_options(parser, profile_default=None, profile_default_text="robust; with --kernel: the file's",
                       profile_aliases=("--profile",))
    add_speed_options(parser, default_text="the constant-speed kernel")
    add_modes(parser)
    parser.add_argument("--calls", type=int, default=1_000_000, help="C++ calls timed (default: %(default)s)")
    parser.add_argument("--python-calls", type=int, default=100_000, help="Python calls timed (default: %(default)s)")
    add_seed(parser, default=0, type=int)


def sample_inputs(track, n: int, seed: int, top_speed: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States [n, 7] near the centerline (lateral ±0.4 m, heading error ±0.4 rad, 2 m/s, random
    steering) and agent actions [n, 2] (steering uniform in ±0.4 rad, 2 m/s); with ``top_speed`` (a
    kernel of speed modes) the states' and the actions' speeds uniform in [0, top_speed]."""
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
    if top_speed is not None:
        states[:, 3] = rng.uniform(0.0, top_speed, n)
        actions[:, 1] = rng.uniform(0.0, top_speed, n)
    return states, actions


def supervised_drive(track, supervisor, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The decisions of a supervised random agent: states [n, 7] and (steer, speed, pending) [n, 3]; over
    a kernel of speed modes the agent's speed is uniform in [0, top] too."""
    rng = np.random.default_rng(seed)
    params = supervisor.params
    car = _core.Vehicle(integrator=params.integrator, dt=params.dt, steer_delay_steps=params.steer_delay_steps)
    x0, y0 = track.centerline.point_at(0.0)
    car.reset(np.array([x0, y0, 0.0, supervisor.speed, track.centerline.heading_at(0.0) % (2 * np.pi), 0.0, 0.0]))
    supervisor.reset(0.0)
    steps = int(round(params.period / params.dt))
    states, actions = np.zeros((n, 7)), np.zeros((n, 3))
    for k in range(n):
        states[k] = car.state
        steer = rng.uniform(-0.4, 0.4)
        speed = rng.uniform(0.0, supervisor.speed) if supervisor.speed_modes else supervisor.speed
        actions[k] = (steer, speed, supervisor.pending_steer)
        d = supervisor.supervise(states[k], steer, speed)
        for _ in range(steps):
            car.step(d.steer, d.speed)
    return states, actions


def bench_kernel_params(args: argparse.Namespace):
    """The kernel the benchmark builds: the profile's (robust by default) with --modes, or with --max-speed a
    robust kernel of (steering, speed) modes (:func:`~supsafe.rl.train_config.speed_kernel_params`)."""
    settings = kernel_settings(args)
    profile = args.kernel_profile or "robust"
    if settings["max_speed"] is None:
        return kernel_params(profile, modes=settings["modes"])
    if profile != "robust":
        raise SupsafeError("--max-speed needs the robust kernel profile (the paper profile has no speed modes)")
    return speed_kernel_params(settings["max_speed"], settings["speeds"], settings["mu"], modes=settings["modes"])


def run(args: argparse.Namespace) -> dict:
    if args.calls <= 0 or args.python_calls <= 0:
        raise ValueError("--calls and --python-calls must be > 0")
    track = load_map(args.map, require_centerline=True)
    centerline = track.centerline
    assert centerline is not None  # require_centerline: load_map raised otherwise
    if args.kernel is not None:
        settings = kernel_settings(args)
        given = [f"--{k.replace('_', '-')}" for k, v in settings.items() if v is not None and k != "max_speed"]
        if given:
            raise SupsafeError(f"{' and '.join(given)}: a kernel file (--kernel) holds its own parameters")
        kernel = load_kernel_option(args.kernel, track, args.kernel_profile)
        kernel_max_speed(args.kernel, kernel, settings["max_speed"])
    else:
        kernel = _core.ViabilityKernel.build(track.grid, bench_kernel_params(args))
    supervisor = _core.Supervisor(kernel, centerline)
    states, actions = supervised_drive(track, supervisor, 4096, args.seed)
    cpp = _core.time_supervisor(supervisor, states, actions, args.calls)
    r_states, r_actions = sample_inputs(track, 4096, args.seed,
                                        float(supervisor.speed) if supervisor.speed_modes else None)
    harsh = _core.time_supervisor(supervisor, r_states, r_actions, max(1, args.calls // 10))

    py_us = np.empty(args.python_calls)
    n = len(states)
    supervise, reset = supervisor.supervise, supervisor.reset
    clock = time.perf_counter_ns
    for k in range(args.python_calls):
        r = k % n
        state, steer, speed, pending = states[r], actions[r, 0], actions[r, 1], actions[r, 2]
        reset(pending)
        t0 = clock()
        supervise(state, steer, speed)
        py_us[k] = (clock() - t0) / 1e3
    return {
        "map": str(args.map),
        "profile": kernel.params.to_dict()["profile"],
        "speeds": int(kernel.params.speeds),
        "max_speed": float(kernel.params.speed),
        "modes": int(kernel.params.modes),
        "cpp_calls": int(cpp["calls"]),
        "cpp_median_us": round(cpp["median_us"], 3),
        "cpp_p99_us": round(cpp["p99_us"], 3),
        "cpp_max_us": round(cpp["max_us"], 3),
        "intervention_fraction": round(cpp["intervened"] / cpp["calls"], 4),
        "python_calls": args.python_calls,
        "python_median_us": round(float(np.median(py_us)), 3),
        "python_p99_us": round(float(np.percentile(py_us, 99)), 3),
        "random_states_median_us": round(harsh["median_us"], 3),
        "random_states_p99_us": round(harsh["p99_us"], 3),
        "random_states_intervention_fraction": round(harsh["intervened"] / harsh["calls"], 4),
    }
