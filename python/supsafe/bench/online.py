"""`supsafe bench online`: the continuous online-training schedule driving the reality-profile
simulator in wall-clock real time at 10 Hz (the real-time driver, through the ROS node's message
path), for ``--seconds`` (60 by default).

The car starts on the map's centerline at 2 m/s with a fresh TD3 agent (the paper's car settings,
batch 40, learning from the first step) under the car supervisor (robust kernel over the authors'
car model); every driving tick grants ``--updates-per-tick`` TD3 updates, run between ticks by a
background thread (``--mode thread``), time-sliced in the control loop (``--mode interleaved``, the
default: on this 2-core machine it missed the fewest deadlines of the three) or
by a child process (``--mode process``: the control loop then never waits for the GIL); ``--compare``
also runs the other modes and reports each under its name.

Figures: ``tick_p50_ms`` / ``tick_p99_ms`` / ``tick_max_ms`` — each tick's latency from its
scheduled time to the drive command (waking up late counts; the emulated world's own work does
not); ``updates_per_tick`` — updates run per driving tick; ``missed_deadlines`` — ticks that sent the
supervisor's safe action because the agent would have been late; ``tick_cpu_p99_ms`` — the tick's
own CPU time (what it costs when nothing preempts it); ``late_ticks`` — ticks whose command left
after the deadline anyway; ``update_ms`` — one update alone (median of 200 after the
run); ``idle_loop_*_ms`` — the same 10 Hz wait with no work at all (up to 20 s): the platform's own
wake-up lateness, a floor under the tick figures. The machine's load average and CPU count are
printed with them: on a shared machine other processes' load shows up in the tail latencies.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ..maps import DEFAULT_MAP


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=60.0, help="wall-clock seconds driven (default: %(default)s)")
    parser.add_argument("--mode", choices=("thread", "interleaved", "process"), default="interleaved",
                        help="how updates run between ticks (default: %(default)s)")
    parser.add_argument("--compare", action="store_true", help="also run the other modes (reported under their names)")
    parser.add_argument("--map", default=DEFAULT_MAP, help="shipped map name or map yaml (default: %(default)s)")
    parser.add_argument("--profile", choices=("robust", "paper"), default="robust", help="kernel profile")
    parser.add_argument("--updates-per-tick", type=int, default=20, help="updates granted per tick (default 20)")
    parser.add_argument("--deadline-ms", type=float, default=20.0, help="tick deadline (default 20 ms)")
    parser.add_argument("--nominal", action="store_true", help="drive the nominal simulator instead of the reality profile")
    parser.add_argument("--seed", type=int, default=0)


def _one(args, mode: str) -> dict:
    from ..maps import load_map
    from ..online import OnlineConfig, car_supervisor, car_vehicle_params, make_trainer
    from ..reality import RealityEnv, RealityProfile
    from ..realtime import RealtimeDriver
    from ..ros2.bridge import MessageBridge
    from ..td3 import TD3, TD3Config

    track = load_map(args.map, require_centerline=True)
    supervisor = car_supervisor(track, profile=args.profile)
    profile = RealityProfile.nominal(seed=args.seed) if args.nominal else RealityProfile(seed=args.seed)
    env = RealityEnv(track_map=track, profile=profile, time_limit=None)
    env.reset(seed=args.seed, options={"speed": 2.0})
    agent = TD3(env.observation_space.shape[0], 1, TD3Config.car(learning_starts=0, seed=args.seed))
    cfg = OnlineConfig(schedule="continuous", updates_per_tick=args.updates_per_tick,
                       deadline_s=args.deadline_ms / 1e3)
    trainer = make_trainer(agent, supervisor, track, cfg, vehicle=car_vehicle_params())
    driver = RealtimeDriver(env, MessageBridge(trainer), mode=mode, jitter_seed=args.seed)
    out = driver.run(seconds=args.seconds)
    update_ms = _update_ms(agent, trainer)
    return {
        "mode": mode,
        "seconds": round(out["wall_s"], 2),
        "ticks": out["ticks"],
        "tick_p50_ms": round(out["tick_p50_ms"], 3),
        "tick_p99_ms": round(out["tick_p99_ms"], 3),
        "tick_max_ms": round(out["tick_max_ms"], 3),
        "tick_cpu_p99_ms": round(out["tick_cpu_p99_ms"], 3),
        "updates_per_tick": round(out["updates_per_driving_tick"], 2),
        "updates": out["updates"],
        "missed_deadlines": out["missed_deadlines"],
        "late_ticks": out["late_ticks"],
        "overruns": out["overruns"],
        "update_ms": None if update_ms is None else round(update_ms, 3),
        "transitions_stored": out["stored"],
        "transitions": out["transitions"],
        "interventions": out["interventions"],
        "crashed": out["crashed"],
        "laps": round(out["laps"], 2),
    }


def _update_ms(agent, trainer) -> float:
    """One update alone, median of 200 on the trained agent's buffer (batch 40) [ms]."""
    if trainer.buffer is None or len(trainer.buffer) == 0:
        return None
    times = []
    for _ in range(200):
        t0 = time.perf_counter()
        agent.update(trainer.buffer, 1)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def _idle_loop(seconds: float) -> dict:
    """The platform's floor: the driver's wait (sleep, then spin the last 0.5 ms) at 10 Hz with no
    work at all; the lateness of each wake-up [ms]. On a shared or virtual machine this alone can
    exceed the tick budget."""
    late = []
    t = time.perf_counter()
    for _ in range(max(10, int(seconds * 10))):
        t += 0.1
        while t - time.perf_counter() > 0.0005:
            time.sleep(t - time.perf_counter() - 0.0005)
        while time.perf_counter() < t:
            pass
        late.append((time.perf_counter() - t) * 1e3)
    a = np.array(late)
    return {"idle_loop_p50_ms": round(float(np.median(a)), 3), "idle_loop_p99_ms": round(float(np.percentile(a, 99)), 3),
            "idle_loop_max_ms": round(float(a.max()), 3)}


def run(args: argparse.Namespace) -> dict:
    if not args.seconds > 0:
        raise ValueError("--seconds must be > 0")
    if args.updates_per_tick < 0:
        raise ValueError("--updates-per-tick must be >= 0")
    started = time.time()
    figures = _one(args, args.mode)
    if args.compare:
        for other in ("thread", "interleaved", "process"):
            if other != args.mode:
                figures[other] = _one(args, other)
    figures.update(_idle_loop(min(args.seconds, 20.0)))
    figures.update({
        "profile": "nominal" if args.nominal else "reality",
        "kernel_profile": args.profile,
        "map": str(args.map),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "bench_wall_s": round(time.time() - started, 1),
    })
    return figures
