"""Wall-clock driver: the online trainer drives a simulated car in real time through the same code
path the ROS 2 node uses.

Each control period the driver (1) sleeps until the tick's time — training meanwhile, in the
trainer's background thread or time-sliced in this loop (``mode``); (2) lets the simulated world
catch up with the wall clock: the car runs its physics for the time that really passed, under the
command it last received; (3) has the sensors publish: a ``LaserScan`` (full scan, noise, dropouts)
and an ``Odometry`` (late, noisy pose) built with :mod:`supsafe.ros2.conversions`; (4) hands both to
the :class:`~supsafe.ros2.bridge.MessageBridge` and ticks it — the node's timer callback does exactly
this; (5) converts the resulting ``AckermannDriveStamped`` back into the car's command.

Tick times are jittered by the reality profile's ``period_jitter_s`` (the timer of a loaded car
computer), on top of the real scheduling jitter. The latency a tick reports runs from its scheduled
time to the command, minus the time the driver spent emulating the world in (2)–(3) (which a real
car does not spend), so waking up late counts. The stamps' time base is the simulated clock, which
follows the wall clock (to within one physics step).
"""

from __future__ import annotations

import csv
import gc
import math
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .errors import SupsafeError
from .ros2 import conversions as C

__all__ = ["MODES", "RealtimeDriver", "SimulatedClock", "save_recording", "load_recording", "RECORDING_COLUMNS",
           "export_driver_bundle", "write_columns"]

#: How training runs between ticks: a worker thread, time-sliced in the control loop, or a child process.
MODES = ("thread", "interleaved", "process")

#: Columns of a recording (:func:`save_recording`), then ``obs_0 .. obs_{n-1}``.
RECORDING_COLUMNS = ("tick", "time", "x", "y", "steer", "speed", "yaw", "yaw_rate", "slip", "pending_steer",
                     "agent_steer", "applied_steer", "applied_speed", "intervened")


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
    """Drives ``env`` (a :class:`~supsafe.reality.RealityEnv`, already reset where the run starts)
    with ``bridge`` (a :class:`~supsafe.ros2.bridge.MessageBridge` over the trainer) in real time.

    ``mode``: ``"thread"`` (the trainer's worker thread trains), ``"interleaved"`` (this loop calls
    ``trainer.train_until`` up to each tick) or ``"process"`` (a child process trains). The trainer's clock is the driver's; ``sleep``
    defaults to ``time.sleep``, or to the clock's own when it is a :class:`SimulatedClock`."""

    def __init__(self, env, bridge, *, mode: str = "thread", sleep: Optional[Callable[[float], None]] = None,
                 jitter_seed: int = 0, spin_s: float = 0.0005) -> None:
        if mode not in MODES:
            raise SupsafeError(f"mode must be one of {MODES}, got {mode!r}")
        if not hasattr(env, "advance") or not hasattr(env, "laser_scan") or not hasattr(env, "odometry"):
            raise SupsafeError("RealtimeDriver needs a supsafe.reality.RealityEnv (advance, laser_scan, odometry)")
        self.env = env
        self.bridge = bridge
        self.trainer = bridge.trainer
        self.mode = mode
        self.clock = self.trainer.clock
        self.sleep = sleep if sleep is not None else (
            self.clock.sleep if isinstance(self.clock, SimulatedClock) else time.sleep)
        # Spinning only makes sense on a real clock; a simulated one moves only when slept on.
        self.spin_s = 0.0 if isinstance(self.clock, SimulatedClock) else float(spin_s)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(jitter_seed), 0x7E1]))
        self.trajectory: list = []  # per tick: time, x, y, yaw, speed, steer (true state), collided

    def run(self, *, laps: Optional[float] = None, seconds: Optional[float] = None,
            max_ticks: Optional[int] = None, on_tick: Optional[Callable[[int, object], None]] = None) -> dict:
        """Drive until ``laps`` laps were driven (progress along the centerline), ``seconds`` of
        wall time passed, ``max_ticks`` ticks ran, or the car crashed. Returns the trainer's
        summary plus ``wall_s``, ``laps``, ``progress_m``, ``crashed``, ``overruns`` (ticks more than
        a period late, rescheduled), ``late_ticks`` (latency above the deadline) and the bridge's
        counters."""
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
        # Everything built so far (networks, maps, kernel) goes to the collector's permanent
        # generation: a full collection during the loop then scans only what the loop made.
        gc.collect()
        gc.freeze()
        t0 = self.clock()
        next_tick = t0
        steps_done = 0
        ticks = overruns = late = 0
        crashed = False
        try:
            while True:
                # (1) wait, training meanwhile
                if self.mode == "interleaved":
                    tr.train_until(next_tick)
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
                ticks += 1
                late += cmd.latency_s > cfg.deadline_s
                st = sim().status(0)
                x = env.vehicle_state()
                self.trajectory.append((now, x[0], x[1], x[4], x[3], x[2], int(st.collided)))
                if on_tick is not None:
                    on_tick(ticks, cmd)
                if st.collided:
                    crashed = True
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
            "overruns": overruns,
            "late_ticks": late,
            **self.bridge.counters(),
        })
        return out

    def _sleep_until(self, t: float) -> None:
        spin = self.spin_s
        while True:
            d = t - self.clock()
            if d <= 0.0:
                return
            if d <= spin:
                break
            self.sleep(d - spin if spin > 0 else d)
        while self.clock() < t:  # the last fraction of a millisecond: spin (sleep overshoots)
            pass

    def trajectory_array(self) -> np.ndarray:
        """[ticks, 7]: time, x, y, yaw, speed, steer (the true state after each tick's physics), collided."""
        return np.array(self.trajectory, dtype=np.float64).reshape(-1, 7)


def write_columns(path, cols: dict) -> Path:
    """Equal-length columns (name -> array) as a CSV with a header line."""
    path = Path(path)
    names = list(cols)
    n = len(cols[names[0]]) if names else 0
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([cols[c][i].item() if hasattr(cols[c][i], "item") else cols[c][i] for c in names])
    return path


def save_recording(path, step_log: dict) -> Path:
    """Write a trainer's :meth:`~supsafe.online.OnlineTrainer.step_log` as CSV (header
    :data:`RECORDING_COLUMNS` then ``obs_k``): the recorded scans and poses the C++ example driver
    (``examples/cpp/kernel_driver.cpp``) and its Python twin replay."""
    path = Path(path)
    obs = np.asarray(step_log["obs"])
    n = len(step_log["tick"])
    header = list(RECORDING_COLUMNS) + [f"obs_{k}" for k in range(obs.shape[1] if obs.ndim == 2 else 0)]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(n):
            row = [int(step_log["tick"][i])] + [repr(float(step_log[c][i])) for c in RECORDING_COLUMNS[1:-1]]
            row.append(int(step_log["intervened"][i]))
            row += [f"{float(v):.7g}" for v in obs[i]]  # float32 values: 7 digits keep them
            w.writerow(row)
    return path


def load_recording(path) -> dict:
    """What :func:`save_recording` wrote: the columns as arrays and ``obs`` [n, beams]."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise SupsafeError(f"{path}: cannot read the recording ({exc})") from None
    if not rows or tuple(rows[0][: len(RECORDING_COLUMNS)]) != RECORDING_COLUMNS:
        raise SupsafeError(f"{path}: not a supsafe recording (expected the header {','.join(RECORDING_COLUMNS)},...)")
    header = rows[0]
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64).reshape(-1, len(header))
    except ValueError as exc:
        raise SupsafeError(f"{path}: malformed recording ({exc})") from None
    out = {c: data[:, k] for k, c in enumerate(RECORDING_COLUMNS)}
    out["tick"] = out["tick"].astype(np.int64)
    out["intervened"] = out["intervened"].astype(np.int64)
    out["obs"] = data[:, len(RECORDING_COLUMNS):].astype(np.float32)
    return out


def export_driver_bundle(track_map, out_dir, *, kernel=None, step_log: Optional[dict] = None) -> dict:
    """Write what a C++ driver (``examples/cpp/kernel_driver.cpp``, ``supsafe/map_io.hpp``) loads:
    ``<name>.pgm`` (the map image as stored, 8-bit P5) with ``<name>.yaml`` naming it (the other keys
    as in the map's own yaml), ``<name>_centerline.csv``, ``<name>.grid.json`` (the grid's size,
    free-cell count and hash, for checking a C++ loader), and optionally ``<name>.kernel``
    (``kernel.save``) and ``recording.csv`` (:func:`save_recording` of ``step_log``). Returns the
    paths. Raises when the PGM would not load as the same grid (e.g. a map that needs its alpha
    channel)."""
    import json
    import shutil

    import yaml
    from PIL import Image

    from .maps import load_map

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = track_map.name
    paths = {"pgm": out / f"{name}.pgm", "yaml": out / f"{name}.yaml", "centerline": out / f"{name}_centerline.csv",
             "grid": out / f"{name}.grid.json"}
    Image.fromarray(np.asarray(track_map.image, dtype=np.uint8), mode="L").save(paths["pgm"])
    meta = yaml.safe_load(Path(track_map.yaml_path).read_text(encoding="utf-8"))
    meta["image"] = paths["pgm"].name
    paths["yaml"].write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None), encoding="utf-8")
    src = Path(track_map.yaml_path).with_name(f"{Path(track_map.yaml_path).stem}_centerline.csv")
    if not src.is_file():
        raise SupsafeError(f"{track_map.yaml_path}: no centerline csv to export")
    shutil.copyfile(src, paths["centerline"])
    again = load_map(paths["yaml"])
    if again.grid.hash != track_map.grid.hash:
        raise SupsafeError(f"{paths['yaml']}: the PGM export does not load as the same grid (hash differs)")
    g = track_map.grid
    paths["grid"].write_text(json.dumps({
        "nx": int(g.nx), "ny": int(g.ny), "resolution": float(g.resolution), "origin": list(g.origin),
        "free_cells": int(np.count_nonzero(g.free_cells)), "hash": f"{int(g.hash):016x}",
    }, indent=2) + "\n", encoding="utf-8")
    if kernel is not None:
        paths["kernel"] = out / f"{name}.kernel"
        kernel.save(str(paths["kernel"]))
    if step_log is not None:
        paths["recording"] = save_recording(out / "recording.csv", step_log)
    return paths
