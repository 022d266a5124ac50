"""Simulator and environment throughput (median of several runs, wall clock):

- ``planner_steps_per_s``: ``gymnasium.make("supsafe/F1Tenth-v0")`` (its default wrappers included),
  20-beam observation, 10 physics steps per env step, uniformly random steering (an untrained
  agent), resetting after every crash or time-out — the loop an RL trainer runs.
- ``vector_planner_steps_per_s``: the same through :class:`~supsafe.sim.vector_env.F1TenthVectorEnv`
  with ``--num-envs`` cars (one C++ call per step, autoreset), counting every car's step.
- ``physics_steps_per_s_1080``: car physics steps per second with the full 1080-beam scan after
  every step (what f1tenth_gym always computes), ``--num-envs`` cars at 2 m/s on ``--threads``
  threads, footprint collision checked; every 50 steps (1 m) the cars are put back at random poses
  on the centerline so the scans stay on the track. ``..._1_thread`` is the same on one thread.

f1tenth_gym on this kind of machine: about 350 planner steps/s (3,100–3,850 physics steps/s with
its 1080-beam scan every step).

The ``*_per_cpu_s`` figures divide by the process's CPU time instead (all threads together): on a
shared machine they show what the code costs, while the wall-clock figures also show how much of
the machine the run got.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ..cli.options import add_map, add_seed, add_steps
from ..track.maps import DEFAULT_MAP, load_map


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_map(parser, default=DEFAULT_MAP)
    add_steps(parser, "env steps per single-env run", default=20000, type=int)
    parser.add_argument("--num-envs", type=int, default=32, help="cars in the vectorised runs (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=0,
                        help="threads for the vectorised runs, 0 = all hardware threads (default: %(default)s)")
    parser.add_argument("--physics-steps", type=int, default=200,
                        help="physics steps (each with every car's full scan) per run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs per figure; the median is reported (default: %(default)s)")
    add_seed(parser, default=0, type=int)


def _median(fn, repeats: int) -> tuple:
    """Medians of (per wall second, per CPU second) over `repeats` runs of fn() -> (count, wall, cpu)."""
    runs = [fn() for _ in range(repeats)]
    return (float(np.median([n / w for n, w, _ in runs])), float(np.median([n / max(c, 1e-9) for n, _, c in runs])))


class _Clock:
    """Wall and process CPU time of a timed section (accumulates over several sections)."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def __enter__(self):
        self._w, self._c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall += time.perf_counter() - self._w
        self.cpu += time.process_time() - self._c


def planner_steps_per_s(track, steps: int, seed: int) -> tuple[int, float, float]:
    import gymnasium as gym

    env = gym.make("supsafe/F1Tenth-v0", track_map=track, random_start=True)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, 1)).astype(np.float32)
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    with _Clock() as clock:
        for k in range(steps):
            _, _, terminated, truncated, _ = step(actions[k])
            if terminated or truncated:
                reset()
    env.close()
    return steps, clock.wall, clock.cpu


def vector_planner_steps_per_s(track, num_envs: int, threads: int, steps: int, seed: int) -> tuple[int, float, float]:
    from ..sim.vector_env import F1TenthVectorEnv

    env = F1TenthVectorEnv(num_envs, track_map=track, random_start=True, num_threads=threads)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, num_envs, 1)).astype(np.float32)
    env.reset(seed=seed)
    with _Clock() as clock:
        for k in range(steps):
            env.step(actions[k])
    env.close()
    return steps * num_envs, clock.wall, clock.cpu


def physics_steps_per_s_1080(track, num_envs: int, threads: int, steps: int, seed: int) -> tuple[int, float, float]:
    from ..sim.simulator import SimSettings, make_simulator, start_pose

    sim = make_simulator(track, SimSettings(num_threads=threads, freeze_on_collision=False), num_envs, seed)
    rng = np.random.default_rng(seed)
    actions = np.column_stack([rng.uniform(-0.2, 0.2, num_envs), np.full(num_envs, 2.0)])

    def place():
        for i in range(num_envs):
            x, y, yaw = start_pose(track, rng, random=True)
            sim.reset(i, np.array([x, y, 0.0, 2.0, yaw, 0.0, 0.0]))

    clock = _Clock()
    done = 0
    while done < steps:
        place()  # not timed
        chunk = min(50, steps - done)
        with clock:
            for _ in range(chunk):
                sim.step(actions, 1, True)
        done += chunk
    return steps * num_envs, clock.wall, clock.cpu


def run(args: argparse.Namespace) -> dict:
    for name in ("steps", "num_envs", "physics_steps", "repeats"):
        if getattr(args, name) <= 0:
            raise ValueError(f"--{name.replace('_', '-')} must be > 0")
    if args.threads < 0:
        raise ValueError("--threads must be >= 0")
    import supsafe  # noqa: F401  (registers the environment)

    track = load_map(args.map, require_centerline=True)
    threads = args.threads or os.cpu_count() or 1
    vec_steps = max(1, args.steps // args.num_envs)
    r = args.repeats
    planner = _median(lambda: planner_steps_per_s(track, args.steps, args.seed), r)
    vector = _median(lambda: vector_planner_steps_per_s(track, args.num_envs, args.threads, vec_steps, args.seed), r)
    physics = _median(lambda: physics_steps_per_s_1080(track, args.num_envs, args.threads, args.physics_steps,
                                                       args.seed), r)
    physics1 = _median(lambda: physics_steps_per_s_1080(track, args.num_envs, 1, args.physics_steps, args.seed), r)
    return {
        "map": str(args.map),
        "planner_steps_per_s": round(planner[0]),
        "vector_planner_steps_per_s": round(vector[0]),
        "physics_steps_per_s_1080": round(physics[0]),
        "physics_steps_per_s_1080_1_thread": round(physics1[0]),
        "planner_steps_per_cpu_s": round(planner[1]),
        "vector_planner_steps_per_cpu_s": round(vector[1]),
        "physics_steps_per_cpu_s_1080": round(physics[1]),
        "num_envs": args.num_envs,
        "threads": threads,
        "cpus": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "repeats": r,
    }
