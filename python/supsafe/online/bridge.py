"""Messages in, drive commands out: the one path from sensor messages to the online trainer that the
ROS 2 node (:mod:`supsafe.ros2.node`) and the real-time simulator driver (:mod:`supsafe.online.driver`)
both take. It imports nothing of ROS: the messages are duck-typed (:mod:`supsafe.online.messages`).

:class:`MessageBridge` converts a ``sensor_msgs/LaserScan`` into the agent's observation and a
``nav_msgs/Odometry`` into a pose measurement (:mod:`supsafe.online.messages`), feeds them to an
:class:`~supsafe.online.trainer.OnlineTrainer`, and turns each tick's :class:`~supsafe.online.config.Command` into an
``ackermann_msgs/AckermannDriveStamped``. A message that cannot be converted is counted and
dropped (never raised into a ROS callback): the trainer's watchdog stops the car when good data
stops coming.
"""

from __future__ import annotations

from typing import Any, Callable

from ..errors import SupsafeError
from . import messages as C

__all__ = ["MessageBridge", "STAMP_SOURCES", "TWIST_USES"]

#: ``header``: a message's age is measured from its header stamp; ``arrival``: from when it arrived.
STAMP_SOURCES = ("header", "arrival")
#: ``auto``: use the odometry twist when it is not all zeros (a particle filter leaves it empty);
#: ``always`` / ``never``.
TWIST_USES = ("auto", "always", "never")


class MessageBridge:
    """Between ROS-shaped messages and an :class:`~supsafe.online.trainer.OnlineTrainer`.

    ``beams``, ``fov``, ``range_scale``: the agent's observation (20 beams over 4.7 rad, / 10 m);
    ``window``: beams either side searched to fill a dropout. ``stamp_source``, ``use_twist``: see
    :data:`STAMP_SOURCES`, :data:`TWIST_USES`. ``drive_type`` / ``frame_id``: the drive message
    class (None: a plain object) and its frame.
    """

    def __init__(self, trainer, *, beams: int | None = None, fov: float = 4.7, range_scale: float = 10.0,
                 window: int = 2, stamp_source: str = "header", use_twist: str = "auto",
                 drive_type: Callable[[], Any] | None = None, frame_id: str = "base_link") -> None:
        if stamp_source not in STAMP_SOURCES:
            raise SupsafeError(f"stamp_source must be one of {STAMP_SOURCES}, got {stamp_source!r}")
        if use_twist not in TWIST_USES:
            raise SupsafeError(f"use_twist must be one of {TWIST_USES}, got {use_twist!r}")
        self.trainer = trainer
        self.beams = int(trainer.agent.obs_dim if beams is None else beams)
        self.fov, self.range_scale, self.window = float(fov), float(range_scale), int(window)
        self.stamp_source, self.use_twist = stamp_source, use_twist
        self.drive_type, self.frame_id = drive_type, frame_id
        self.scans = self.poses = 0
        self.rejected_scans = self.rejected_poses = 0
        self.last_error: str | None = None

    def on_scan(self, msg: Any, now: float | None = None) -> bool:
        """A LaserScan arrived (``now``: arrival time on the trainer's time base). False when it was
        rejected."""
        try:
            obs, stamp = C.scan_to_observation(msg, self.beams, self.fov, self.range_scale, self.window)
            if self.stamp_source == "arrival":
                stamp = self._now(now)
            self.trainer.observe_scan(obs, stamp)
        except SupsafeError as exc:
            self.rejected_scans += 1
            self.last_error = f"scan: {exc}"
            return False
        self.scans += 1
        return True

    def on_odom(self, msg: Any, now: float | None = None) -> bool:
        """An Odometry arrived. False when it was rejected."""
        try:
            p = C.odometry_to_pose(msg)
            stamp = self._now(now) if self.stamp_source == "arrival" else p["stamp"]
            twist = self.use_twist == "always" or (self.use_twist == "auto" and p["has_twist"])
            if twist:
                self.trainer.observe_pose(p["x"], p["y"], p["yaw"], stamp, speed=p["speed"], yaw_rate=p["yaw_rate"],
                                          slip=p["slip"])
            else:
                self.trainer.observe_pose(p["x"], p["y"], p["yaw"], stamp)
        except SupsafeError as exc:
            self.rejected_poses += 1
            self.last_error = f"odometry: {exc}"
            return False
        self.poses += 1
        return True

    def tick(self, now: float, started: float | None = None):
        """The trainer's tick: returns ``(command, drive message)``."""
        cmd = self.trainer.tick(now=now, started=started)
        return cmd, C.make_drive(cmd.steer, cmd.speed, now, self.frame_id, self.drive_type)

    def drive_stop(self, now: float):
        """A stop (speed 0, the last steering held) as a drive message: for shutdown and failures."""
        return C.make_drive(self.trainer.estimator.steer_command_at(now), 0.0, now, self.frame_id, self.drive_type)

    def _now(self, now: float | None) -> float:
        if now is None:
            raise SupsafeError("stamp_source='arrival' needs the arrival time")
        return float(now)

    def counters(self) -> dict:
        return {"scans": self.scans, "poses": self.poses, "rejected_scans": self.rejected_scans,
                "rejected_poses": self.rejected_poses, "last_error": self.last_error}
