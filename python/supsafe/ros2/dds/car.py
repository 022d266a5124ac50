"""A simulated F1Tenth car on DDS: it publishes what the car's drivers publish and executes the drive
commands it receives, in real time.

The world is a :class:`~supsafe.sim.reality.RealityEnv` (nominal profile: no reality gap, so what
is measured is the wire and the node) whose physics catches up with the wall clock before every
message. It publishes a ``sensor_msgs/LaserScan`` at ``scan_hz`` (40 Hz: a Hokuyo UST-10LX) with the
sensor-data QoS, and a ``nav_msgs/Odometry`` at ``pose_hz`` as the particle filter does — reliable,
depth 1, stamped when published, the twist's linear x only (:data:`PARTICLE_FILTER_POSE_HZ`). It
subscribes ``/drive`` as the ackermann mux does (reliable) and records, for each command, when it
arrived, its stamp and values; the car executes the latest command.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from cyclonedds.core import WaitSet
from cyclonedds.sub import InvalidSample
from cyclonedds.util import duration

from ...errors import SupsafeError
from ...online import messages as C
from ...sim.reality import RealityEnv, RealityProfile
from ..qos import ACKERMANN_MUX_DRIVE, PARTICLE_FILTER_POSE, QOS_PROFILES
from .idl import AckermannDriveStamped, LaserScan, Odometry
from .transport import DdsTransport

__all__ = ["SimulatedCar", "PARTICLE_FILTER_POSE_HZ", "SCAN_HZ"]

#: The LiDAR's rate (Hokuyo UST-10LX, the F1Tenth car's).
SCAN_HZ = 40.0
#: The particle filter's pose rate: it publishes one pose per odometry message it receives (the
#: VESC's odometry); the F1Tenth guide asks for 30 Hz or more.
PARTICLE_FILTER_POSE_HZ = 30.0


class SimulatedCar:
    """The car of ``track`` on ``transport``'s participant (topics: the node's defaults)."""

    def __init__(self, transport: DdsTransport, track, *, scan_hz: float = SCAN_HZ,
                 pose_hz: float = PARTICLE_FILTER_POSE_HZ, scan_topic: str = "/scan",
                 odom_topic: str = "/pf/pose/odom", drive_topic: str = "/drive", seed: int = 0,
                 clock: Callable[[], float] = time.time) -> None:
        for name, hz in (("scan_hz", scan_hz), ("pose_hz", pose_hz)):
            if not (isinstance(hz, (int, float)) and math.isfinite(hz) and hz > 0):
                raise SupsafeError(f"{name} must be a positive number, got {hz!r}")
        self.transport = transport
        self.scan_period, self.pose_period = 1.0 / float(scan_hz), 1.0 / float(pose_hz)
        self.clock = clock
        self.env = RealityEnv(track_map=track, profile=RealityProfile.nominal(seed=seed), time_limit=None)
        self.env.reset(seed=seed)
        self.scan_writer = transport.writer(scan_topic, LaserScan, QOS_PROFILES["sensor_data"])
        self.odom_writer = transport.writer(odom_topic, Odometry, PARTICLE_FILTER_POSE)
        self.drive_reader = transport.reader(drive_topic, AckermannDriveStamped, ACKERMANN_MUX_DRIVE)
        self._waitset = WaitSet(transport.participant)
        self._waitset.attach(transport.read_condition(self.drive_reader))

    def wait_for_node(self, timeout_s: float = 20.0) -> bool:
        """Until the node's readers and writer are matched with the car's (False after ``timeout_s``)."""
        end = time.monotonic() + timeout_s
        m = DdsTransport.matched
        while time.monotonic() < end:
            if m(self.scan_writer) and m(self.odom_writer) and m(self.drive_reader):
                return True
            time.sleep(0.02)
        return False

    def run(self, seconds: float) -> dict:
        """Drive for ``seconds`` of wall time. Returns ``start`` and ``end`` (wall clock), ``receipts``
        (arrival, stamp in ns, steer, speed — one row per drive message), ``scans``, ``poses``,
        ``collided`` and ``progress_m``."""
        env, clock = self.env, self.clock
        dt = env.settings.dt
        t0 = clock()
        end = t0 + float(seconds)
        steps = 0
        next_scan, next_pose = t0, t0 + 0.5 * self.pose_period  # the filter is not in phase with the LiDAR
        receipts: list = []
        scans = poses = 0
        collided = False
        start_s = env.simulator.status(0).progress
        while True:
            now = clock()
            if now >= end or collided:
                break
            wake = min(next_scan, next_pose, end)
            if wake > now:
                self._waitset.wait(duration(seconds=wake - now))
                now = clock()
            due = int((now - t0) / dt) - steps  # the world catches up with the wall clock
            if due > 0:
                env.advance(due * dt)
                steps += due
            for msg in self.drive_reader.take(N=64):
                if isinstance(msg, InvalidSample):  # no data: the node's writer went away
                    continue
                steer, speed, _ = C.drive_to_command(msg)
                stamp = msg.header.stamp
                receipts.append((now, int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec), steer, speed))
                env.hold(steer, speed)
            if now >= next_scan:
                s = env.laser_scan()
                self.scan_writer.write(C.make_laser_scan(s["ranges"], s["angle_min"], s["angle_increment"],
                                                         s["range_min"], s["range_max"], clock(), msg_type=LaserScan))
                scans += 1
                late = now - next_scan >= self.scan_period  # more than a period late: no burst to catch up
                next_scan = now + self.scan_period if late else next_scan + self.scan_period
            if now >= next_pose:
                o = env.odometry()
                speed = math.hypot(o["vx"], o["vy"])
                self.odom_writer.write(C.make_odometry(o["x"], o["y"], o["yaw"], clock(), vx=speed, frame_id="map",
                                                       msg_type=Odometry))
                poses += 1
                late = now - next_pose >= self.pose_period
                next_pose = now + self.pose_period if late else next_pose + self.pose_period
            collided = bool(env.simulator.status(0).collided)
        return {"start": t0, "end": clock(), "receipts": receipts, "scans": scans, "poses": poses, "collided": collided,
                "progress_m": float(env.simulator.status(0).progress - start_s)}
