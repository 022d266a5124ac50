"""Wall-clock driver: the online trainer drives a simulated car in real time through the same code
path the ROS 2 node uses.

Each control period the driver (1) sleeps until the tick's time — training meanwhile, in the
trainer's background thread or time-sliced in this loop (``mode``); (2) lets the simulated world
catch up with the wall clock: the car runs its physics for the time that really passed, under the
command it last received; (3) has the sensors publish: a ``LaserScan`` (full scan, noise, dropouts)
and an ``Odometry`` (late, noisy pose) built with :mod:`supsafe.online.messages`; (4) hands both to
the :class:`~supsafe.online.bridge.MessageBridge` and ticks it — the node's timer callback does exactly
this; (5) converts the resulting ``AckermannDriveStamped`` back into the car's command.

Tick times are jittered by the reality profile's ``period_jitter_s`` (the timer of a loaded car
computer), on top of the real scheduling jitter. The latency a tick reports runs from its scheduled
time to the command, minus the time the driver spent emulating the world in (2)–(3) (which a real
car does not spend), so waking up late counts. The stamps' time base is the simulated clock, which
follows the wall clock (to within one physics step).

The loop's tuning is :mod:`supsafe.online.tuning`'s, its files :mod:`supsafe.online.recording`'s.
"""

from __future__ import annotations

import gc
import math
import time
from typing import Callable

import numpy as np

from ..errors import SupsafeError
from . import messages as C
from .recording import RECORDING_COLUMNS, export_driver_bundle, load_recording, save_recording, write_columns
from .ring import Ring
from .trainer import OnlineTrainer
from .tuning import GC_MODES, AppliedTuning, LoopTuning, collect_after_tick

# The recording and tuning names stay importable from here (their home until the split).
__all__ = ["MODES", "GC_MODES", "LoopTuning", "collect_after_tick", "RealtimeDriver", "SimulatedClock",
           "save_recording", "load_recording", "RECORDING_COLUMNS", "TIMING_COLUMNS", "LATE_CAUSES", "lateness",
           "export_driver_bundle", "write_columns"]

#: How training runs between ticks: a worker thread, time-sliced in the control loop, or a child process.
MODES = ("thread", "interleaved", "process")

#: Per tick of :meth:`RealtimeDriver.timing_log` (times on the trainer's clock): ``scheduled``
#: (the tick's time), ``train_end`` (interleaved: when the last update before it ended; else NaN),
#: ``wake`` (when the wait returned), ``emulation_s`` (the simulated world's catch-up and sensors,
#: not counted in the latency), ``latency_s``, ``start_delay_s``, ``work_s``, ``cpu_s``, ``gc_s``
#: (the trainer's record of the tick) and ``collect_s`` (the loop's own collection after the tick).
TIMING_COLUMNS = ("scheduled", "train_end", "wake", "emulation_s", "latency_s", "start_delay_s", "work_s", "cpu_s",
                  "gc_s", "collect_s")

#: What made a late tick late (its largest share of the latency): ``training_overrun`` (an update
#: before it ran past the tick's time: interleaved mode), ``late_wake`` (the wait returned late: the
#: thread was not running when its time came), ``before_tick`` (between the wake-up and the
#: trainer's tick: message conversion), ``tick_gc`` (a garbage collection inside the tick),
#: ``tick_cpu`` (the tick thread's other CPU time in the tick — its work, or a stall the platform
#: charges as CPU time), ``tick_wait`` (the tick was not on the CPU: preempted, or waiting for the
#: GIL in thread mode).
LATE_CAUSES = ("training_overrun", "late_wake", "before_tick", "tick_gc", "tick_cpu", "tick_wait")



_T_LAT, _T_DELAY, _T_WORK, _T_CPU, _T_GC = (OnlineTrainer.TICK_COLUMNS.index(n) for n in
                                           ("latency_s", "start_delay_s", "work_s", "cpu_s", "gc_s"))



class SimulatedClock:
    """A clock that moves only when slept on: ``clock()`` reads it, ``clock.sleep(d)`` advances it.
    With it (and ``mode="interleaved"``) the driver runs the same loop as fast as the machine
    allows and deterministically — tests, and ``reproduce real --simulated-clock``. Latencies read
    0 on it: the work between two reads takes no simulated time."""

    def __init__(self, start: float = 0.0) -> None:
        self.now = float(start)

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.now += float(seconds)


class RealtimeDriver:
    """Drives ``env`` (a :class:`~supsafe.sim.reality.RealityEnv`, already reset where the run starts)
    with ``bridge`` (a :class:`~supsafe.online.bridge.MessageBridge` over the trainer) in real time.

    ``mode``: ``"thread"`` (the trainer's worker thread trains), ``"interleaved"`` (this loop calls
    ``trainer.train_until`` up to each tick) or ``"process"`` (a child process trains). The
    trainer's clock is the driver's; ``sleep`` defaults to ``time.sleep``, or to the clock's own
    when it is a :class:`SimulatedClock`. ``tuning``: see :class:`LoopTuning` (default: its
    defaults; on a simulated clock only its collector mode applies — nothing waits there)."""

    def __init__(self, env, bridge, *, mode: str = "thread", sleep: Callable[[float], None] | None = None,
                 jitter_seed: int = 0, tuning: LoopTuning | None = None) -> None:
        if mode not in MODES:
            raise SupsafeError(f"mode must be one of {MODES}, got {mode!r}")
        if not hasattr(env, "advance") or not hasattr(env, "laser_scan") or not hasattr(env, "odometry"):
            raise SupsafeError("RealtimeDriver needs a supsafe.sim.reality.RealityEnv (advance, laser_scan, odometry)")
        self.env = env
        self.bridge = bridge
        self.trainer = bridge.trainer
        self.mode = mode
        self.clock = self.trainer.clock
        simulated = isinstance(self.clock, SimulatedClock)
        self.sleep = sleep if sleep is not None else (self.clock.sleep if simulated else time.sleep)
        tuning = (tuning if tuning is not None else LoopTuning()).validate()
        if simulated:  # nothing to wait for: no spinning, no real-time priority for a loop that never sleeps
            tuning = LoopTuning.plain(gc=tuning.gc, spin_s=0.0)
        self.tuning = tuning
        self.spin_s = tuning.spin_s
        self._rng = np.random.default_rng(np.random.SeedSequence([int(jitter_seed), 0x7E1]))
        # The last run's ticks, bounded like the trainer's records (its log_capacity).
        cap = max(int(self.trainer.config.log_capacity), 1)
        self._trajectory = Ring(cap, 7)  # time, x, y, yaw, speed, steer (true state), collided
        self._timing = Ring(cap, len(TIMING_COLUMNS))

    def run(self, *, laps: float | None = None, seconds: float | None = None,
            max_ticks: int | None = None, on_tick: Callable[[int, object], None] | None = None) -> dict:
        """Drive until ``laps`` laps were driven (progress along the centerline), ``seconds`` of
        wall time passed, ``max_ticks`` ticks ran, the car crashed, or the supervisor stopped it for good
        (:attr:`OnlineTrainer.stopped_for_good`: it would stand for ever). Returns the trainer's
        summary plus ``wall_s``, ``laps``, ``progress_m``, ``crashed``, ``stopped_for_good``, ``overruns``
        (ticks more than a period late, rescheduled), ``late_ticks`` (latency above the deadline, this run), the
        lateness breakdown (:meth:`timing_summary`), ``tuning`` (what of :class:`LoopTuning` took
        effect) and the bridge's counters."""
        if laps is None and seconds is None and max_ticks is None:
            raise SupsafeError("give laps, seconds or max_ticks")
        env, tr = self.env, self.trainer
        cfg = tr.config
        period = cfg.period_s
        jitter = float(getattr(env.profile, "period_jitter_s", 0.0))
        length = env.track_map.centerline.length
        dt = env.settings.dt
        sim = lambda: env.simulator  # noqa: E731 - the active zone's simulator
        start_progress = sim().status(0).progress
        if self.mode in ("thread", "process"):
            tr.start(self.mode)
        manual_gc = self.tuning.gc == "manual"
        timing, trajectory = self._timing, self._trajectory
        timing.count = trajectory.count = 0
        # Everything built so far (networks, maps, kernel) goes to the collector's permanent
        # generation: a collection during the loop then scans only what the loop made.
        gc.collect()
        gc.freeze()
        tuned = AppliedTuning(self.tuning, tr).__enter__()  # undone in the finally below
        t0 = self.clock()
        next_tick = t0
        steps_done = 0
        ticks = overruns = late = 0
        crashed = False
        try:
            while True:
                # (1) wait, training meanwhile
                train_end = math.nan
                if self.mode == "interleaved":
                    tr.train_until(next_tick)
                    train_end = self.clock()
                self._sleep_until(next_tick)
                scheduled = next_tick
                w0 = self.clock()
                # (2) the world catches up with the wall clock
                due = int(math.floor((w0 - t0) / dt + 1e-9)) - steps_done
                if due > 0:
                    env.advance(due * dt)
                    steps_done += due
                now = env.time
                # (3) the sensors publish
                s = env.laser_scan()
                scan_msg = C.make_laser_scan(s["ranges"], s["angle_min"], s["angle_increment"], s["range_min"],
                                             s["range_max"], s["stamp"])
                o = env.odometry()
                odom_msg = C.make_odometry(o["x"], o["y"], o["yaw"], o["stamp"], o["vx"], o["vy"], o["yaw_rate"])
                emulation = self.clock() - w0
                # (4) the node's path: messages in, tick, drive message out
                self.bridge.on_scan(scan_msg, now)
                self.bridge.on_odom(odom_msg, now)
                cmd, drive = self.bridge.tick(now, started=scheduled + emulation)
                # (5) the car receives the command
                steer, speed, _ = C.drive_to_command(drive)
                env.hold(steer, speed)
                rec = tr.last_tick_record()  # a view: read it before the next tick
                # (6) the command is out: now is the time to collect garbage (manual mode)
                collect = math.nan
                if manual_gc:
                    g0 = self.clock()
                    collect_after_tick(ticks)
                    collect = self.clock() - g0
                timing.rows[timing.next_index()] = (scheduled, train_end, w0, emulation, rec[_T_LAT], rec[_T_DELAY],
                                                    rec[_T_WORK], rec[_T_CPU], rec[_T_GC], collect)
                ticks += 1
                late += cmd.latency_s > cfg.deadline_s
                st = sim().status(0)
                x = env.vehicle_state()
                trajectory.rows[trajectory.next_index()] = (now, x[0], x[1], x[4], x[3], x[2], st.collided)
                if on_tick is not None:
                    on_tick(ticks, cmd)
                if st.collided:
                    crashed = True
                    break
                if tr.stopped_for_good:  # nothing moves it now but the operator (the caller)
                    break
                progress = st.progress - start_progress
                if laps is not None and progress >= laps * length:
                    break
                if seconds is not None and self.clock() - t0 >= seconds:
                    break
                if max_ticks is not None and ticks >= max_ticks:
                    break
                # next tick, jittered like the car's timer; a tick more than a period late is
                # rescheduled from now rather than run in a burst
                next_tick += period + (self._rng.normal(0.0, jitter) if jitter > 0 else 0.0)
                if self.clock() > next_tick + period:
                    overruns += 1
                    next_tick = self.clock()
        finally:
            tuned.close()
            gc.unfreeze()
            tr.stop()  # joins the worker (thread mode) and stores every queued transition
            tr.flush_pending()
        wall = self.clock() - t0
        st = sim().status(0)
        out = tr.summary()
        out.update({
            "mode": self.mode,
            "wall_s": wall,
            "laps": (st.progress - start_progress) / length,
            "progress_m": st.progress - start_progress,
            "crashed": crashed,
            "stopped_for_good": bool(tr.stopped_for_good),
            "overruns": overruns,
            "late_ticks": late,
            **self.timing_summary(cfg.deadline_s),
            "tuning": {**self.tuning.to_dict(), "applied": tuned.applied},
            **self.bridge.counters(),
        })
        return out

    def timing_log(self) -> dict:
        """The last run's ticks (the latest ``log_capacity``): the columns of :data:`TIMING_COLUMNS`."""
        rows = self._timing.ordered()
        return {name: rows[:, k] for k, name in enumerate(TIMING_COLUMNS)}

    def timing_summary(self, deadline_s: float) -> dict:
        """:func:`lateness` of the last run (its latest ``log_capacity`` ticks)."""
        return lateness(self._timing.ordered(), deadline_s)

    def _sleep_until(self, t: float) -> None:
        spin = self.spin_s
        while True:
            d = t - self.clock()
            if d <= 0.0:
                return
            if d <= spin:
                break
            self.sleep(d - spin if spin > 0 else d)
        while self.clock() < t:  # the last part: spin (a sleep wakes up late)
            pass

    def trajectory_array(self) -> np.ndarray:
        """[ticks, 7] of the last run (its latest ``log_capacity`` ticks): time, x, y, yaw, speed,
        steer (the true state after each tick's physics), collided."""
        return self._trajectory.ordered()


def lateness(timing: np.ndarray, deadline_s: float) -> dict:
    """Where the latency of ``timing``'s ticks ([ticks, TIMING_COLUMNS]) arose, in milliseconds:
    ``late_wake_*`` how late the wait returned (the platform: the loop's thread was not running when
    its time came), ``latency_less_late_wake_p99_ms`` (the latency without that lateness),
    ``training_overrun_*`` (interleaved: ticks an update ran into), ``collect_*``
    (the loop's own collections, outside ticks), and ``late_causes``: for each tick later than
    ``deadline_s``, its largest share of the latency (:data:`LATE_CAUSES`). Empty for no ticks."""
    T = np.asarray(timing, dtype=np.float64).reshape(-1, len(TIMING_COLUMNS))
    if len(T) == 0:
        return {}
    c = {name: T[:, k] for k, name in enumerate(TIMING_COLUMNS)}
    train_end = np.where(np.isnan(c["train_end"]), -np.inf, c["train_end"])
    overrun = np.clip(train_end - c["scheduled"], 0.0, None)
    wake_late = np.clip(c["wake"] - np.maximum(c["scheduled"], train_end), 0.0, None)
    before = np.clip(c["start_delay_s"] - overrun - wake_late, 0.0, None)
    gc_share = c["gc_s"]
    cpu_share = np.clip(c["cpu_s"] - gc_share, 0.0, None)
    tick_wait = np.clip(c["work_s"] - c["cpu_s"], 0.0, None)
    shares = np.stack([overrun, wake_late, before, gc_share, cpu_share, tick_wait], axis=1)
    late = c["latency_s"] > deadline_s
    counts = np.bincount(np.argmax(shares[late], axis=1), minlength=len(LATE_CAUSES)) if late.any() \
        else np.zeros(len(LATE_CAUSES), dtype=int)
    collect = c["collect_s"][~np.isnan(c["collect_s"])]

    def ms(a, q):
        return round(float(np.percentile(a, q)) * 1e3, 3) if len(a) else None

    return {
        # the latency less the wait's lateness: what the loop's own work (and stalls within it) adds
        "latency_less_late_wake_p99_ms": ms(np.clip(c["latency_s"] - wake_late, 0.0, None), 99),
        "late_wake_p50_ms": ms(wake_late, 50),
        "late_wake_p99_ms": ms(wake_late, 99),
        "late_wake_max_ms": ms(wake_late, 100),
        "training_overrun_ticks": int((overrun > 0).sum()),
        "training_overrun_max_ms": ms(overrun, 100),
        "collect_p99_ms": ms(collect, 99),
        "collect_max_ms": ms(collect, 100),
        "late_causes": {name: int(n) for name, n in zip(LATE_CAUSES, counts)},
    }
