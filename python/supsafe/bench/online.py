"""`supsafe bench online`: the continuous online-training schedule driving the reality-profile
simulator in wall-clock real time at 10 Hz (the real-time driver, through the ROS node's message
path), for ``--seconds`` (60 by default).

The car starts on the map's centerline at 2 m/s with a fresh TD3 agent (the paper's car settings,
batch 40, learning from the first step) under the car supervisor (robust kernel over the authors'
car model); every driving tick grants ``--updates-per-tick`` TD3 updates, run between ticks by a
background thread (``--mode thread``), time-sliced in the control loop (``--mode interleaved``, the
default) or by a child process (``--mode process``: the control loop then never waits for the GIL);
``--compare`` also runs the other modes and reports each under its name. The loop runs with
:class:`~supsafe.online.tuning.LoopTuning`'s defaults (manual garbage collection, SCHED_FIFO, mlockall,
a 2 ms spin at the end of each wait; ``--plain`` asks nothing of the system, the options below
change one thing each); ``tuning.applied`` says what took effect.

Required figures, as measured: ``tick_p50_ms`` / ``tick_p99_ms`` / ``tick_max_ms`` — each tick's
latency from its scheduled time to the drive command (waking up late counts; the emulated world's
own work does not); ``updates_per_tick`` — updates run per driving tick; ``missed_deadlines`` —
ticks that sent the supervisor's safe action because the agent would have been late.

Where the latency arises (the same ticks, split; see :data:`supsafe.online.driver.LATE_CAUSES`):
``tick_cpu_p99_ms`` — the tick thread's CPU time; ``tick_work_p99_ms`` — the tick's own wall
time; ``late_wake_*_ms`` — how late the loop's wait returned (nothing of the loop's ran);
``latency_less_late_wake_p99_ms`` — the latency without that lateness;
``late_ticks`` — commands after the deadline, with ``late_causes`` (each late tick's largest
share) and ``late_ticks_cpu_within_deadline`` (late ticks whose own CPU time stayed within the
deadline: the time went to waiting, not to the tick's work); ``missed_deadlines_late_start`` —
missed deadlines whose tick began too late to ask the agent at all.

The platform's floor, measured after the runs: ``idle_loop_*_ms`` — the same 10 Hz wait (same
tuning) with no work at all (up to 20 s): how late each wake-up is; ``spin_probe`` — a loop that
does nothing but read the clock (``--probe-seconds``, one process per CPU at once, at the loop's
SCHED_FIFO priority, so no process of this machine can preempt it): gaps longer than 2 ms are times
it did not run although it never waited — the host (a virtual machine's) took the CPU; ``cpu_charged``
is the share of that gap time still counted as the process's CPU time (stalls the host does not
report as steal: CPU time cannot tell those from work); ``simultaneous`` counts gaps on one CPU
that overlap a gap on the other. Each run also reports ``others_cpu_share`` (CPU time other
processes of this machine used during it, per CPU-second) and ``steal_share`` (what the host
reported as stolen): on a shared machine other processes' load shows up in the tail latencies.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ..cli.options import (
    CAR_MAX_SPEED_HELP,
    add_kernel_options,
    add_map,
    add_modes,
    add_seed,
    add_speed_options,
    kernel_settings,
)
from ..errors import SupsafeError
from ..track.maps import DEFAULT_MAP


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=60.0, help="wall-clock seconds driven (default: %(default)s)")
    parser.add_argument("--mode", choices=("thread", "interleaved", "process"), default="interleaved",
                        help="how updates run between ticks (default: %(default)s)")
    parser.add_argument("--compare", action="store_true", help="also run the other modes (reported under their names)")
    add_map(parser, default=DEFAULT_MAP)
    add_kernel_options(parser, profile_aliases=("--profile",))
    add_speed_options(parser, default_text="the constant-speed kernel at 2 m/s", help=CAR_MAX_SPEED_HELP)
    add_modes(parser)
    parser.add_argument("--updates-per-tick", type=int, default=20,
                        help="updates granted per tick (default: %(default)s)")
    parser.add_argument("--deadline-ms", type=float, default=20.0, help="tick deadline [ms] (default: %(default)s)")
    parser.add_argument("--nominal", action="store_true",
                        help="drive the nominal simulator instead of the reality profile")
    add_seed(parser, default=0, type=int)
    t = parser.add_argument_group("loop tuning (default: supsafe.online.tuning.LoopTuning's defaults)")
    t.add_argument("--plain", action="store_true",
                   help="ask nothing of the system (automatic gc, normal priority, no mlockall, 0.5 ms spin); "
                        "the options below still apply on top")
    t.add_argument("--gc", choices=("auto", "manual"), default=None, help="garbage collection in the loop")
    t.add_argument("--priority", type=int, default=None, help="SCHED_FIFO priority of the tick thread (0: none)")
    t.add_argument("--lock-memory", choices=("on", "off"), default=None, help="mlockall during the run")
    t.add_argument("--spin-ms", type=float, default=None, help="spin this long at the end of each wait")
    t.add_argument("--tick-cpu", type=int, default=None,
                   help="pin the tick thread to this CPU and the trainer to the others (-1: no pinning)")
    parser.add_argument("--probe-seconds", type=float, default=10.0,
                        help="seconds of the clock-reading spin probe, 0: skip (default: %(default)s)")


def _tuning(args):
    from ..online.tuning import LoopTuning

    base = LoopTuning.plain() if getattr(args, "plain", False) else LoopTuning()
    changes = {}
    if getattr(args, "gc", None) is not None:
        changes["gc"] = args.gc
    if getattr(args, "priority", None) is not None:
        changes["priority"] = args.priority or None
    if getattr(args, "lock_memory", None) is not None:
        changes["lock_memory"] = args.lock_memory == "on"
    if getattr(args, "spin_ms", None) is not None:
        changes["spin_s"] = args.spin_ms / 1e3
    if getattr(args, "tick_cpu", None) is not None:
        changes["tick_cpu"] = None if args.tick_cpu < 0 else args.tick_cpu
    from dataclasses import replace

    return replace(base, **changes).validate()


def car_kernel_parameters(args):
    """The car kernel's parameters of --kernel-profile, --max-speed, --speeds, --mu and --modes; None with
    --kernel FILE (which holds its own: the others are refused)."""
    from ..online.car import car_kernel_params

    settings = kernel_settings(args)
    if args.kernel is not None:
        given = [f"--{k.replace('_', '-')}" for k, v in settings.items() if v is not None]
        if given:
            raise SupsafeError(f"{' and '.join(given)}: a kernel file (--kernel) holds its own parameters")
        return None
    return car_kernel_params(args.kernel_profile, **settings)


def _one(args, mode: str) -> dict:
    from ..online.bridge import MessageBridge
    from ..online.car import car_supervisor, car_vehicle_params, make_trainer
    from ..online.config import OnlineConfig
    from ..online.driver import RealtimeDriver
    from ..rl.td3 import TD3, TD3Config
    from ..sim.reality import RealityEnv, RealityProfile
    from ..track.maps import load_map

    track = load_map(args.map, require_centerline=True)
    supervisor = car_supervisor(track, profile=args.kernel_profile, kernel=args.kernel,
                                kernel_parameters=car_kernel_parameters(args))
    profile = RealityProfile.nominal(seed=args.seed) if args.nominal else RealityProfile(seed=args.seed)
    env = RealityEnv(track_map=track, profile=profile, time_limit=None)
    env.reset(seed=args.seed, options={"speed": 2.0})
    agent = TD3(int(np.prod(env.observation_space.shape)), 1, TD3Config.car(learning_starts=0, seed=args.seed))
    # over a kernel of speed modes the agent asks for its top speed (supervise_action), the fallbacks too
    speed = float(supervisor.speed) if supervisor.speed_modes else 2.0
    cfg = OnlineConfig(schedule="continuous", updates_per_tick=args.updates_per_tick,
                       deadline_s=args.deadline_ms / 1e3, speed=speed)
    mu = kernel_settings(args)["mu"]  # the estimator's model is the kernel's
    vehicle = car_vehicle_params(None if mu is None else {"mu": mu})
    trainer = make_trainer(agent, supervisor, track, cfg, vehicle=vehicle)
    driver = RealtimeDriver(env, MessageBridge(trainer), mode=mode, jitter_seed=args.seed, tuning=_tuning(args))
    before = _cpu_times()
    out = driver.run(seconds=args.seconds)
    machine = _machine_share(before, _cpu_times())
    update_ms = _update_ms(agent, trainer)
    r3 = lambda v: None if v is None else round(v, 3)  # noqa: E731
    return {
        "mode": mode,
        "seconds": round(out["wall_s"], 2),
        "ticks": out["ticks"],
        "tick_p50_ms": r3(out["tick_p50_ms"]),
        "tick_p99_ms": r3(out["tick_p99_ms"]),
        "tick_max_ms": r3(out["tick_max_ms"]),
        "updates_per_tick": round(out["updates_per_driving_tick"], 2),
        "missed_deadlines": out["missed_deadlines"],
        "missed_deadlines_late_start": out["missed_deadlines_late_start"],
        "late_ticks": out["late_ticks"],
        "late_ticks_cpu_within_deadline": out["late_ticks_cpu_within_deadline"],
        "late_causes": out.get("late_causes"),
        "tick_cpu_p50_ms": r3(out["tick_cpu_p50_ms"]),
        "tick_cpu_p99_ms": r3(out["tick_cpu_p99_ms"]),
        "tick_work_p50_ms": r3(out["tick_work_p50_ms"]),
        "tick_work_p99_ms": r3(out["tick_work_p99_ms"]),
        "tick_start_delay_p99_ms": r3(out["tick_start_delay_p99_ms"]),
        "latency_less_late_wake_p99_ms": out.get("latency_less_late_wake_p99_ms"),
        "late_wake_p50_ms": out.get("late_wake_p50_ms"),
        "late_wake_p99_ms": out.get("late_wake_p99_ms"),
        "late_wake_max_ms": out.get("late_wake_max_ms"),
        "training_overrun_ticks": out.get("training_overrun_ticks"),
        "training_overrun_max_ms": out.get("training_overrun_max_ms"),
        "ticks_with_gc": out["ticks_with_gc"],
        "collect_p99_ms": out.get("collect_p99_ms"),
        "overruns": out["overruns"],
        "updates": out["updates"],
        "update_ms": None if update_ms is None else round(update_ms, 3),
        "transitions_stored": out["stored"],
        "transitions": out["transitions"],
        "interventions": out["interventions"],
        "crashed": out["crashed"],
        "laps": round(out["laps"], 2),
        **machine,
        "tuning": out["tuning"],
    }


def _cpu_times() -> dict | None:
    """Machine-wide CPU time from /proc/stat (busy = user + nice + system + irq + softirq; steal:
    time the host ran something else while a CPU of this machine wanted to run) and this process
    tree's own CPU time, in seconds; None where /proc/stat does not exist."""
    import resource

    try:
        with open("/proc/stat", encoding="ascii") as fh:
            f = [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    hz = os.sysconf("SC_CLK_TCK")
    own = sum(getattr(resource.getrusage(w), k) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
              for k in ("ru_utime", "ru_stime"))
    return {"busy": (f[0] + f[1] + f[2] + f[5] + f[6]) / hz, "steal": f[7] / hz if len(f) > 7 else 0.0,
            "own": own, "t": time.perf_counter()}


def _machine_share(before: dict | None, after: dict | None) -> dict:
    """Over a run: the share of the machine's CPU time other processes used, and the share the
    host reported as stolen (per CPU-second)."""
    if before is None or after is None:
        return {}
    cap = (after["t"] - before["t"]) * (os.cpu_count() or 1)
    others = (after["busy"] - before["busy"]) - (after["own"] - before["own"])
    return {"others_cpu_share": round(max(others, 0.0) / cap, 3),
            "steal_share": round((after["steal"] - before["steal"]) / cap, 3)}


def _update_ms(agent, trainer) -> float | None:
    """One update alone, median of 200 on the trained agent's buffer (batch 40) [ms]; None when the
    buffer is empty."""
    if trainer.buffer is None or len(trainer.buffer) == 0:
        return None
    times = []
    for _ in range(200):
        t0 = time.perf_counter()
        agent.update(trainer.buffer, 1)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def _idle_loop(seconds: float, tuning) -> dict:
    """The platform's floor: the driver's wait (sleep, then spin the tuning's last ``spin_s``) at
    10 Hz with no work at all, under the same tuning; the lateness of each wake-up [ms]. On a
    shared or virtual machine this alone can exceed the tick budget."""
    from ..online.tuning import AppliedTuning

    late = []
    spin = tuning.spin_s
    before = _cpu_times()
    with AppliedTuning(tuning, None):
        t = time.perf_counter()
        for _ in range(max(10, int(seconds * 10))):
            t += 0.1
            while t - time.perf_counter() > spin:
                time.sleep(max(t - time.perf_counter() - spin, 0.0))
            while time.perf_counter() < t:
                pass
            late.append((time.perf_counter() - t) * 1e3)
    machine = _machine_share(before, _cpu_times())
    a = np.array(late)
    return {"idle_loop_p50_ms": round(float(np.median(a)), 3),
            "idle_loop_p99_ms": round(float(np.percentile(a, 99)), 3),
            "idle_loop_max_ms": round(float(a.max()), 3),
            "idle_loop_over_10ms": int((a > 10.0).sum()), "idle_loop_wakeups": len(a),
            **{f"idle_loop_{k}": v for k, v in machine.items()}}


def _spin_gaps(seconds: float, cpu, priority, queue) -> None:
    """Child of :func:`_spin_probe`: read the clock for ``seconds`` on ``cpu`` (at SCHED_FIFO
    ``priority`` when given and permitted: then no process of this machine can preempt it); report
    each gap over 1 ms as (start, length, thread CPU time over it)."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    fifo = False
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            fifo = True
        except (OSError, AttributeError):
            pass
    pc, tt = time.perf_counter, time.thread_time
    t0 = last = pc()
    c_last = tt()
    gaps = []
    while True:
        t, c = pc(), tt()
        if t - last > 0.001:
            gaps.append((last, t - last, c - c_last))
        last, c_last = t, c
        if t - t0 > seconds:
            break
    queue.put((cpu, fifo, t0, last, gaps))


def _spin_probe(seconds: float, priority=None) -> dict:
    """A clock-reading spin loop on every CPU at once (one process each, pinned, at the loop's
    SCHED_FIFO ``priority``): the gaps it sees are the platform's stalls; see the module docstring."""
    import multiprocessing as mp

    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [None]
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_spin_gaps, args=(seconds, c, priority, q), daemon=True) for c in cpus]
    for p in procs:
        p.start()
    results = [q.get(timeout=seconds + 60.0) for _ in procs]
    for p in procs:
        p.join(10.0)
    results.sort(key=lambda r: (r[0] is None, r[0]))
    per_cpu = {}
    arrays = []
    for cpu, fifo, t0, t1, gaps in results:
        g = np.array(gaps, dtype=np.float64).reshape(-1, 3)
        arrays.append(g)
        big = g[g[:, 1] > 0.002]
        per_cpu[str(cpu)] = {
            "sched_fifo": fifo,
            "gaps_over_2ms": len(big),
            "gaps_over_10ms": int((g[:, 1] > 0.01).sum()),
            "max_gap_ms": round(float(g[:, 1].max()) * 1e3, 2) if len(g) else 0.0,
            "stalled_share": round(float(big[:, 1].sum()) / (t1 - t0), 4),
            "cpu_charged": round(float(big[:, 2].sum() / big[:, 1].sum()), 3) if len(big) else None,
        }
    out = {"seconds": seconds, "per_cpu": per_cpu}
    if len(arrays) >= 2:
        a, b = (x[x[:, 1] > 0.002] for x in arrays[:2])
        both = sum(1 for s, d, _ in a if ((b[:, 0] < s + d) & (b[:, 0] + b[:, 1] > s)).any())
        out["simultaneous"] = {"gaps_cpu0": len(a), "of_them_overlapping_a_gap_on_cpu1": both}
    return out


def run(args: argparse.Namespace) -> dict:
    if not args.seconds > 0:
        raise ValueError("--seconds must be > 0")
    if args.updates_per_tick < 0:
        raise ValueError("--updates-per-tick must be >= 0")
    if getattr(args, "probe_seconds", 0.0) < 0:
        raise ValueError("--probe-seconds must be >= 0")
    tuning = _tuning(args)
    started = time.time()
    figures = _one(args, args.mode)
    if args.compare:
        for other in ("thread", "interleaved", "process"):
            if other != args.mode:
                figures[other] = _one(args, other)
    figures.update(_idle_loop(min(args.seconds, 20.0), tuning))
    if getattr(args, "probe_seconds", 0.0) > 0:
        figures["spin_probe"] = _spin_probe(args.probe_seconds, tuning.priority)
    figures.update({
        "profile": "nominal" if args.nominal else "reality",
        "kernel_profile": args.kernel_profile,
        "map": str(args.map),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "bench_wall_s": round(time.time() - started, 1),
    })
    return figures
