"""The node's loop over DDS, without rclpy: the same session (:func:`supsafe.ros2.node.build_session`:
trainer, message bridge, pacer) as the rclpy node, the same topics and QoS parameters, one thread
that waits for samples the way rclpy's executor does. For machines without ROS 2 and for the wire
test; a car with ROS 2 runs the rclpy node (:func:`supsafe.ros2.node.run_node`)."""

from __future__ import annotations

import threading
import time
from typing import Callable

from cyclonedds.core import WaitSet
from cyclonedds.sub import InvalidSample
from cyclonedds.util import duration

from ...errors import SupsafeError
from ...online.tuning import collect_after_tick
from ..node import Session
from ..qos import qos_profile
from .idl import AckermannDriveStamped, LaserScan, Odometry
from .transport import DdsTransport

__all__ = ["DdsNode", "TICK_RECORD_COLUMNS"]

#: One row per tick of :attr:`DdsNode.ticks`: the tick's time (its drive stamp, ns), the stamp of the
#: newest scan the bridge had taken (ns; 0: none), the command's steer and speed, whether its source
#: was the deadline fallback, the watchdog, and the trainer's latency of the tick [s].
TICK_RECORD_COLUMNS = ("stamp_ns", "scan_stamp_ns", "steer", "speed", "deadline", "watchdog", "latency_s")

_NS = 1_000_000_000


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * _NS + int(stamp.nanosec)


class DdsNode:
    """``session``'s node on ``transport``'s participant."""

    def __init__(self, session: Session, transport: DdsTransport, *, clock: Callable[[], float] = time.time) -> None:
        p = session.params
        self.session, self.transport, self.clock = session, transport, clock
        self.pacer = session.pacer
        session.bridge.drive_type = AckermannDriveStamped
        self.scan_reader = transport.reader(p["scan_topic"], LaserScan, qos_profile(p["scan_qos"], "scan_qos"))
        self.odom_reader = transport.reader(p["odom_topic"], Odometry, qos_profile(p["odom_qos"], "odom_qos"))
        self.drive_writer = transport.writer(p["drive_topic"], AckermannDriveStamped,
                                             qos_profile(p["drive_qos"], "drive_qos"))
        self._waitset = WaitSet(transport.participant)
        for reader in (self.scan_reader, self.odom_reader):
            self._waitset.attach(transport.read_condition(reader))
        self.ticks: list = []
        self.drive_messages = 0
        self._scan_ns = 0
        self._manual_gc = session.tuning is not None and session.tuning.gc == "manual"

    def run(self, seconds: float | None = None, stop: threading.Event | None = None) -> dict:
        """Spin until ``seconds`` passed or ``stop`` is set (either or both), then stop the car and
        the trainer. Returns the trainer's summary, the bridge's counters, ``drive_messages`` and
        ``repeats``."""
        if seconds is None and stop is None:
            raise SupsafeError("give seconds or a stop event")
        s, pacer = self.session, self.pacer
        end = None if seconds is None else self.clock() + float(seconds)
        if s.role == "train" and not s.trainer.running:
            s.trainer.start(s.params["trainer_mode"])
        try:
            while not (stop is not None and stop.is_set()):
                now = self.clock()
                if end is not None and now >= end:
                    break
                wait = min(pacer.next_event(now) - now, 0.05)  # look at `stop` at least every 50 ms
                if wait > 0:
                    self._waitset.wait(duration(seconds=wait))
                now = self.clock()
                # an InvalidSample carries no data, only a change of its writer's state (gone, disposed)
                for msg in self.odom_reader.take(N=64):
                    if not isinstance(msg, InvalidSample):
                        s.bridge.on_odom(msg, now)
                scanned = False
                for msg in self.scan_reader.take(N=64):
                    if not isinstance(msg, InvalidSample) and s.bridge.on_scan(msg, now):
                        self._scan_ns, scanned = _stamp_ns(msg.header.stamp), True
                if (scanned and pacer.tick_on_scan(now)) or pacer.timer_tick_due(now):
                    self._tick(now)
                else:
                    drive = pacer.repeat(now)
                    if drive is not None:
                        self.drive_writer.write(drive)
                        self.drive_messages += 1
        finally:
            now = self.clock()
            self.drive_writer.write(s.bridge.drive_stop(now))
            s.trainer.stop()
        return {**s.trainer.summary(), **s.bridge.counters(), "drive_messages": self.drive_messages,
                "repeats": pacer.repeats}

    def _tick(self, now: float) -> None:
        s = self.session
        try:
            cmd, drive = s.bridge.tick(now)
        except SupsafeError:  # the trainer's worker failed: stop the car
            drive = s.bridge.drive_stop(now)
            self.drive_writer.write(drive)
            self.pacer.ticked(now, drive)
            raise
        self.drive_writer.write(drive)
        self.drive_messages += 1
        self.pacer.ticked(now, drive)
        self.ticks.append((_stamp_ns(drive.header.stamp), self._scan_ns, cmd.steer, cmd.speed,
                           cmd.source == "deadline", cmd.source == "watchdog", cmd.latency_s))
        if self._manual_gc:
            collect_after_tick(len(self.ticks))
