"""The ROS 2 wire test: a simulated car (:class:`~supsafe.ros2.dds.car.SimulatedCar`) in one process and
the supervised trainer's node (:class:`~supsafe.ros2.dds.node.DdsNode`) in another, talking ROS 2 over
DDS on the loopback interface (:func:`~supsafe.ros2.dds.transport.loopback_config`, a domain of
their own).

Measured, after ``warmup_s`` from the car's start:

- **scan-to-drive**: from the stamp of the newest scan a tick used (the car stamps each scan when it
  publishes it) to the arrival of that tick's drive message at the car — the wire both ways, the
  bridge, the supervisor and the agent; **tick-to-drive**: from the tick's own stamp to the arrival;
- **missed deadlines**: ticks whose agent action came too late (the supervisor's safe action went
  out instead), and watchdog stops;
- the **commands**: every drive message the car received is finite, its steering within the car's
  servo limits and its speed in [0, the node's speed]; the longest gap between two drive messages
  (the ackermann mux drops a driver after ``mux_timeout_s``).

:func:`wiretest_report` computes all of it from the two processes' records (tested without DDS).
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import queue
import time

import numpy as np

from ...errors import SupsafeError
from ...online.car import car_vehicle_params
from ...track.maps import load_map
from ..node import DEFAULTS, build_session
from .car import PARTICLE_FILTER_POSE_HZ, SCAN_HZ, SimulatedCar
from .node import TICK_RECORD_COLUMNS, DdsNode
from .transport import DdsTransport, loopback_config

__all__ = ["run_wiretest", "wiretest_report", "TARGETS"]

#: The issue's targets for the 60 s loopback run at 10 Hz.
TARGETS = {"scan_to_drive_p99_ms": 20.0, "missed_deadlines": 0}

_NS = 1_000_000_000
_COL = {name: i for i, name in enumerate(TICK_RECORD_COLUMNS)}


def _node_process(role, params, domain_id, config, ready, stop, results) -> None:
    try:
        session = build_session(role, params)
        node = DdsNode(session, DdsTransport(domain_id, config))
        ready.set()
        summary = node.run(stop=stop)
        results.put(("node", {"summary": summary, "ticks": node.ticks, "speed": session.trainer.config.speed}))
    except BaseException as exc:  # noqa: B036 - the parent must hear why, whatever it was
        results.put(("node", {"error": f"node: {type(exc).__name__}: {exc}"}))
        ready.set()


def _car_process(map_name, domain_id, config, scan_hz, pose_hz, seconds, ready, stop, results) -> None:
    try:
        car = SimulatedCar(DdsTransport(domain_id, config), load_map(map_name, require_centerline=True),
                           scan_hz=scan_hz, pose_hz=pose_hz)
        if not ready.wait(300.0):
            raise SupsafeError("the node did not start within 300 s")
        if not car.wait_for_node(30.0):
            raise SupsafeError("the node's readers and writer were not discovered within 30 s on the loopback "
                               "interface (DDS discovery failed)")
        results.put(("car", car.run(seconds)))
    except BaseException as exc:  # noqa: B036
        results.put(("car", {"error": f"car: {type(exc).__name__}: {exc}"}))
    finally:
        stop.set()


def _pct(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None


def wiretest_report(ticks: list, receipts: list, *, car_start: float, car_end: float, warmup_s: float,
                    speed: float, steer_limits: tuple, mux_timeout_s: float = 0.2) -> dict:
    """The figures of one wire test from the node's tick records (:data:`TICK_RECORD_COLUMNS`) and
    the car's receipts ((arrival s, stamp ns, steer, speed)); only the ticks from ``car_start +
    warmup_s`` to 0.1 s before ``car_end`` (the car stopped listening then) count."""
    t_from_ns = int(round((car_start + warmup_s) * _NS))
    t_to_ns = int(round((car_end - 0.1) * _NS))
    arrival_of: dict = {}
    for arrival, stamp_ns, _, _ in receipts:
        arrival_of.setdefault(int(stamp_ns), float(arrival))  # the first copy: the tick's own message
    kept = [t for t in ticks if t_from_ns <= int(t[_COL["stamp_ns"]]) <= t_to_ns]
    s2d, t2d = [], []
    lost = 0
    for t in kept:
        stamp_ns, scan_ns = int(t[_COL["stamp_ns"]]), int(t[_COL["scan_stamp_ns"]])
        arrival = arrival_of.get(stamp_ns)
        if arrival is None:
            lost += 1
            continue
        t2d.append(arrival - stamp_ns / _NS)
        if scan_ns > 0:
            s2d.append(arrival - scan_ns / _NS)
    s2d_ms, t2d_ms = np.array(s2d) * 1e3, np.array(t2d) * 1e3
    p99 = _pct(s2d_ms, 99)
    window = [r for r in receipts if r[0] >= car_start + warmup_s]
    lo, hi = steer_limits
    bad = [r for r in window if not (math.isfinite(r[2]) and math.isfinite(r[3]) and lo <= r[2] <= hi
                                     and 0.0 <= r[3] <= speed + 1e-6)]
    arrivals = np.sort(np.array([r[0] for r in window]))
    gaps = np.diff(arrivals) * 1e3 if arrivals.size > 1 else np.zeros(0)
    missed = sum(bool(t[_COL["deadline"]]) for t in kept)
    report = {
        "ticks": len(kept),
        "ticks_received": len(kept) - lost,
        "ticks_lost": lost,
        "scan_to_drive_p50_ms": _pct(s2d_ms, 50),
        "scan_to_drive_p99_ms": p99,
        "scan_to_drive_max_ms": float(s2d_ms.max()) if s2d_ms.size else None,
        "tick_to_drive_p50_ms": _pct(t2d_ms, 50),
        "tick_to_drive_p99_ms": _pct(t2d_ms, 99),
        "tick_to_drive_max_ms": float(t2d_ms.max()) if t2d_ms.size else None,
        "missed_deadlines": int(missed),
        "watchdog_stops": int(sum(bool(t[_COL["watchdog"]]) for t in kept)),
        "drive_messages_received": len(window),
        "commands_out_of_limits": len(bad),
        "drive_gap_max_ms": float(gaps.max()) if gaps.size else None,
        "drive_gaps_over_mux_timeout": int((gaps > mux_timeout_s * 1e3).sum()),
    }
    report["targets_met"] = bool(p99 is not None and p99 <= TARGETS["scan_to_drive_p99_ms"]
                                 and missed <= TARGETS["missed_deadlines"] and not bad and lost == 0)
    return report


def run_wiretest(seconds: float = 10.0, *, map_name: str = "lab17", kernel_profile: str = "paper",
                 role: str = "train", tick_on: str = "scan", rate_hz: float = 10.0, drive_rate_hz: float = 20.0,
                 scan_hz: float = SCAN_HZ, pose_hz: float = PARTICLE_FILTER_POSE_HZ, warmup_s: float = 1.0,
                 domain_id: int | None = None, interface: str = "lo", node_params: dict | None = None) -> dict:
    """Run the wire test for ``seconds`` (plus ``warmup_s``) and return :func:`wiretest_report`'s
    figures with the run's settings, the trainer's summary and the car's counters."""
    if not (isinstance(seconds, (int, float)) and seconds > 0 and warmup_s >= 0):
        raise SupsafeError(f"seconds must be > 0 and warmup_s >= 0, got {seconds!r}, {warmup_s!r}")
    domain = 1 + os.getpid() % 100 if domain_id is None else int(domain_id)  # apart from other runs
    params = {**(node_params or {}), "map": map_name, "kernel_profile": kernel_profile, "tick_on": tick_on,
              "rate_hz": float(rate_hz), "drive_rate_hz": float(drive_rate_hz), "out_dir": ""}
    p = {**DEFAULTS, **params}
    config = loopback_config(interface)
    ctx = mp.get_context("spawn")
    ready, stop, results = ctx.Event(), ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_node_process, args=(role, params, domain, config, ready, stop, results),
                         name="supsafe-wiretest-node"),
             ctx.Process(target=_car_process, args=(map_name, domain, config, scan_hz, pose_hz,
                                                    float(seconds) + float(warmup_s), ready, stop, results),
                         name="supsafe-wiretest-car")]
    t0 = time.monotonic()
    for proc in procs:
        proc.start()
    got: dict = {}
    deadline = t0 + float(seconds) + float(warmup_s) + 400.0
    try:
        while len(got) < 2 and time.monotonic() < deadline:
            try:
                who, value = results.get(timeout=1.0)
            except queue.Empty:
                if not any(proc.is_alive() for proc in procs):
                    break
                continue
            got[who] = value
            if who == "node" and "error" in value:
                stop.set()
    finally:
        stop.set()
        for proc in procs:
            proc.join(timeout=30.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5.0)
    errors = [v["error"] for v in got.values() if "error" in v]
    if errors or len(got) < 2:
        raise SupsafeError("; ".join(errors) or f"the wire test's processes ended without results ({sorted(got)})")
    node, car = got["node"], got["car"]
    vp = car_vehicle_params()
    report = wiretest_report(node["ticks"], car["receipts"], car_start=car["start"], car_end=car["end"],
                             warmup_s=warmup_s, speed=float(node["speed"]), steer_limits=(vp.s_min, vp.s_max),
                             mux_timeout_s=float(p["mux_timeout_s"]))
    summary = node["summary"]
    return {
        "seconds": float(seconds), "warmup_s": float(warmup_s), "role": role, "map": map_name,
        "kernel_profile": kernel_profile, "tick_on": tick_on, "rate_hz": float(rate_hz),
        "drive_rate_hz": float(drive_rate_hz), "scan_hz": float(scan_hz), "pose_hz": float(pose_hz),
        "interface": interface, "domain_id": domain,
        **report,
        "targets": TARGETS,
        "scans_published": car["scans"], "poses_published": car["poses"],
        "scans_taken": summary["scans"], "poses_taken": summary["poses"],
        "rejected_scans": summary["rejected_scans"], "rejected_poses": summary["rejected_poses"],
        "last_rejection": summary["last_error"],
        "drive_messages_sent": summary["drive_messages"], "repeats_sent": summary["repeats"],
        "collided": car["collided"], "progress_m": car["progress_m"],
        "interventions": summary["interventions"], "updates": summary["updates"],
        "trainer_tick_p99_ms": summary["tick_p99_ms"], "wall_s": time.monotonic() - t0,
    }
