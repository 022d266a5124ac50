"""An online run as a ROS 2 bag: :class:`RecordingBridge` sits where a
:class:`~supsafe.online.bridge.MessageBridge` is used (the real-time driver, the node) and records
what passes through it, on the car's clock (the trainer's time base):

* ``/scan`` and ``/odom`` — the messages as they arrived (stamps of their own, log time = arrival);
* ``/drive`` — every command the tick sent (stops included);
* ``/supsafe/decision`` — each driving tick's decision with the state estimate and FIFO assumption
  the supervisor checked (``source`` says what sent the command; ``reward`` is the supervised
  reward; the pose-after fields hold the checked state's pose, the next tick's not being known);
* ``/supsafe/events`` — interventions, no-safe-action ticks, episode ends, updates (run in the
  background since the tick before), watchdog stops, missed deadlines, training stops.

``step`` (and each message's sequence) is the tick index.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .bag_writer import BagWriter
from .ros_types import DECISION_TYPE, DRIVE_TYPE, EVENT_TYPE, ODOMETRY_TYPE, SCAN_TYPE, typestore
from .sim_recorder import (
    DECISION_TOPIC,
    DRIVE_TOPIC,
    EVENT_TOPIC,
    ODOM_TOPIC,
    SCAN_TOPIC,
    TOPICS,
    make_header,
    stamp_ns,
)

__all__ = ["RecordingBridge"]

_NOT_DRIVING = {"watchdog": "watchdog_stop", "deadline": "missed_deadline", "training_stop": "training_stop"}


class RecordingBridge:
    """``bridge`` (a MessageBridge) with every message and decision also written to the bag
    ``directory/file_name``; everything else is the bridge's own. Call :meth:`close` at the end."""

    def __init__(self, bridge, directory, file_name: str = "online.mcap") -> None:
        self.bridge = bridge
        self.trainer = bridge.trainer
        self.writer = BagWriter(directory, file_name)
        for topic, (type_name, qos) in TOPICS.items():
            self.writer.add_topic(topic, type_name, qos)
        self._types = typestore().types
        self._updates = int(self.trainer.updates)
        self._episodes = int(self.trainer.episodes)

    def __getattr__(self, name: str) -> Any:  # counters, drive_stop, ...: the bridge's
        return getattr(self.bridge, name)

    # ---- the bridge's three calls ------------------------------------------------------------
    def on_scan(self, msg, now: float | None = None) -> bool:
        ok = self.bridge.on_scan(msg, now)
        self._write(SCAN_TOPIC, self._scan(msg), msg, now)
        return ok

    def on_odom(self, msg, now: float | None = None) -> bool:
        ok = self.bridge.on_odom(msg, now)
        self._write(ODOM_TOPIC, self._odometry(msg), msg, now)
        return ok

    def tick(self, now: float, started: float | None = None):
        cmd, drive = self.bridge.tick(now, started)
        tr, ns, k = self.trainer, stamp_ns(now), int(cmd.tick)
        self.writer.write(DRIVE_TOPIC, self._drive(drive), ns, k)
        step = tr.last_step
        if step is not None:
            self._decision(now, k, cmd, step)
        elif cmd.source in _NOT_DRIVING:
            self._event(now, k, _NOT_DRIVING[cmd.source])
        if tr.episodes > self._episodes:
            self._event(now, k, "episode_end", count=tr.episodes - self._episodes)
            self._episodes = tr.episodes
        updates = int(tr.updates)
        if updates > self._updates:
            losses = tr.last_losses or {}
            self._event(now, k, "update", count=updates - self._updates,
                        critic_loss=float(losses.get("critic_loss", math.nan)),
                        actor_loss=float(losses.get("actor_loss", math.nan)))
            self._updates = updates
        return cmd, drive

    def close(self) -> None:
        self.writer.close()

    # ---- messages ------------------------------------------------------------------------------
    def _write(self, topic: str, message, original, now: float | None) -> None:
        t = float(now) if now is not None else _stamp(original.header.stamp)
        self.writer.write(topic, message, stamp_ns(t), self.trainer.ticks)

    def _header(self, header):
        T = self._types
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=int(header.stamp.sec), nanosec=int(header.stamp.nanosec)),
            frame_id=str(header.frame_id))

    def _scan(self, m):
        return self._types[SCAN_TYPE](
            header=self._header(m.header), angle_min=float(m.angle_min), angle_max=float(m.angle_max),
            angle_increment=float(m.angle_increment), time_increment=float(m.time_increment),
            scan_time=float(m.scan_time), range_min=float(m.range_min), range_max=float(m.range_max),
            ranges=np.asarray(m.ranges, dtype=np.float32), intensities=np.asarray(m.intensities, dtype=np.float32))

    def _odometry(self, m):
        T = self._types
        p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
        vec = T["geometry_msgs/msg/Vector3"]
        return T[ODOMETRY_TYPE](
            header=self._header(m.header), child_frame_id=str(m.child_frame_id),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(p.x), y=float(p.y),
                                                                                      z=float(p.z)),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](
                                                     x=float(q.x), y=float(q.y), z=float(q.z), w=float(q.w))),
                covariance=np.asarray(m.pose.covariance, dtype=np.float64)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=vec(x=float(tw.linear.x), y=float(tw.linear.y), z=float(tw.linear.z)),
                    angular=vec(x=float(tw.angular.x), y=float(tw.angular.y), z=float(tw.angular.z))),
                covariance=np.asarray(m.twist.covariance, dtype=np.float64)))

    def _drive(self, m):
        T, d = self._types, m.drive
        return T[DRIVE_TYPE](header=self._header(m.header), drive=T["ackermann_msgs/msg/AckermannDrive"](
            steering_angle=float(d.steering_angle), steering_angle_velocity=float(d.steering_angle_velocity),
            speed=float(d.speed), acceleration=float(d.acceleration), jerk=float(d.jerk)))

    def _decision(self, now: float, k: int, cmd, step: tuple) -> None:
        obs, state, pending, agent_steer, sa = step
        T, s = self._types, np.asarray(state, dtype=np.float64)
        ns = stamp_ns(now)
        intervened = cmd.source != "agent"
        header = make_header(now, "map")
        self.writer.write(DECISION_TOPIC, T[DECISION_TYPE](
            header=header, step=k, episode=int(self.trainer.episodes), source=cmd.source,
            status=sa.status if sa is not None else "", fallback=sa.fallback if sa is not None else "",
            mode=int(sa.decision.mode) if sa is not None else -1, intervened=bool(intervened),
            agent_steer=float(agent_steer), agent_speed=float(self.trainer.supervisor.speed)
            if self.trainer.supervisor is not None else float(cmd.speed),
            applied_steer=float(cmd.steer), applied_speed=float(cmd.speed), state=s, pending_steer=float(pending),
            observation=np.asarray(obs, dtype=np.float32), reward=-1.0 if intervened else 0.0, terminated=intervened,
            truncated=False, collision=False, x=float(s[0]), y=float(s[1]), yaw=float(s[4]), speed=float(s[3]),
            laps=0, progress=math.nan), ns, k)
        if intervened:
            self._event(now, k, "intervention", detail=cmd.source)
        if cmd.source == "no_safe_action":
            self._event(now, k, "no_safe_action")

    def _event(self, now: float, k: int, kind: str, *, count: int = 1, critic_loss: float = math.nan,
               actor_loss: float = math.nan, detail: str = "") -> None:
        T, ns = self._types, stamp_ns(now)
        header = make_header(now, "map")
        self.writer.write(EVENT_TOPIC, T[EVENT_TYPE](
            header=header, step=k, episode=int(self.trainer.episodes), kind=kind, count=int(count),
            critic_loss=critic_loss, actor_loss=actor_loss, detail=detail), ns, k)


def _stamp(stamp) -> float:
    return int(stamp.sec) + int(stamp.nanosec) * 1e-9
