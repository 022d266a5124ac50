"""A simulated run as a ROS 2 bag: per planner step the scan, the pose, the command and the
supervisor's decision, and the run's events, on the simulated clock (see docs/logs.md).

Per step ``k`` (stamped ``k * period``, the time the supervisor checks the agent's action):

* ``/scan`` — ``sensor_msgs/msg/LaserScan``: every beam of the simulator's scan pattern from the true
  pose (1080 over 4.7 rad by default), ray-marched by a LiDAR of its own without noise, so recording
  never draws from the run's random streams (the agent's observation, noise included, is in the
  decision);
* ``/odom`` — ``nav_msgs/msg/Odometry`` in the ``map`` frame: the true pose and the body-frame
  twist (``v cos β``, ``v sin β``, yaw rate), what a particle filter's ``/pf/pose/odom`` gives a car;
* ``/drive`` — ``ackermann_msgs/msg/AckermannDriveStamped``: the command applied;
* ``/supsafe/decision`` — ``supsafe_msgs/msg/Decision``: status, fallback, kernel mode, the agent's
  and the applied command, the exact state and actuator-FIFO assumption the supervisor checked, the
  observation, and the per-step log's columns;
* ``/supsafe/events`` — ``supsafe_msgs/msg/TrainingEvent``: interventions, no-safe-action steps,
  crashes, laps, episode ends, updates, lap starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from ..online.messages import yaw_to_quaternion
from ..safety.supervised_action import normalised_steer
from ..sim.wrappers import pending_steer, true_state
from .bag_writer import QOS_RELIABLE, QOS_SENSOR_DATA, BagWriter
from .ros_types import DECISION_TYPE, DRIVE_TYPE, EVENT_TYPE, ODOMETRY_TYPE, SCAN_TYPE, typestore

__all__ = ["SCAN_TOPIC", "ODOM_TOPIC", "DRIVE_TOPIC", "DECISION_TOPIC", "EVENT_TOPIC", "TOPICS", "StepInputs",
           "SimBagRecorder", "supervisor_of", "stamp_ns", "make_header"]

SCAN_TOPIC = "/scan"
ODOM_TOPIC = "/odom"
DRIVE_TOPIC = "/drive"
DECISION_TOPIC = "/supsafe/decision"
EVENT_TOPIC = "/supsafe/events"
#: topic -> (type, offered QoS) of every topic a supsafe bag holds.
TOPICS = {
    SCAN_TOPIC: (SCAN_TYPE, QOS_SENSOR_DATA),
    ODOM_TOPIC: (ODOMETRY_TYPE, QOS_RELIABLE),
    DRIVE_TOPIC: (DRIVE_TYPE, QOS_RELIABLE),
    DECISION_TOPIC: (DECISION_TYPE, QOS_RELIABLE),
    EVENT_TOPIC: (EVENT_TYPE, QOS_RELIABLE),
}


def stamp_ns(seconds: float) -> int:
    """Seconds on the run's clock -> integer nanoseconds."""
    return int(round(float(seconds) * 1e9))


def make_header(t: float, frame_id: str):
    """A ``std_msgs/msg/Header`` stamped ``t`` seconds."""
    T = typestore().types
    ns = stamp_ns(t)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000,
                                                                           nanosec=ns % 1_000_000_000),
                                    frame_id=frame_id)


def supervisor_of(env):
    """The supervisor in ``env``'s wrapper chain (a :class:`~supsafe.sim.wrappers.SupervisorWrapper`'s), or None."""
    try:
        return env.get_wrapper_attr("supervisor")
    except AttributeError:
        return None


@dataclass
class StepInputs:
    """What the supervisor is about to see at a step: taken before the step runs."""

    state: np.ndarray  #: the true 7-D state
    pending_steer: float  #: the supervisor's FIFO assumption (no supervisor: the FIFO's head)
    observation: np.ndarray  #: the agent's input
    ranges: np.ndarray  #: the full scan from the true pose [m]


class SimBagRecorder:
    """Writes a simulated run's bag (:class:`~supsafe.logs.bag_writer.BagWriter`) from the steps the
    loop hands it. ``resume_below``: continue an existing bag, keeping its steps below that."""

    def __init__(self, directory, file_name: str, *, resume_below: int | None = None) -> None:
        if resume_below is None:
            self.writer = BagWriter(directory, file_name)
            for topic, (type_name, qos) in TOPICS.items():
                self.writer.add_topic(topic, type_name, qos)
        else:
            self.writer = BagWriter.resume(directory, file_name, resume_below, TOPICS)
        self._types = typestore().types
        self._lidar: Any = None  # a noiseless _core.Lidar over the environment's map
        self._lidar_env: Any = None
        self._angles = (0.0, 0.0, 30.0)

    # ---- before a step ---------------------------------------------------------------------
    def capture(self, env, obs, supervisor=None) -> StepInputs:
        """The state, FIFO assumption, observation and full scan the step's check starts from
        (``supervisor``: the one checking the step, default the one in ``env``'s wrappers)."""
        base = env.unwrapped
        supervisor = supervisor if supervisor is not None else supervisor_of(env)
        state = true_state(env)
        pending = float(supervisor.pending_steer) if supervisor is not None else pending_steer(env)
        return StepInputs(state=state, pending_steer=pending, observation=np.asarray(obs, dtype=np.float32).copy(),
                          ranges=self._scan(base, state))

    def _scan(self, base, state) -> np.ndarray:
        if self._lidar_env is not base:
            settings = base.settings
            params = settings.lidar_params()
            params.noise_std = 0.0  # its own noiseless LiDAR: the run's noise stream is left alone
            self._lidar = _core.Lidar(base.track_map.grid, params)
            self._lidar_env = base
            n, fov = int(settings.num_beams), float(settings.fov)
            self._angles = (-fov / 2.0, fov / (n - 1) if n > 1 else 0.0, float(settings.max_range))
        assert self._lidar is not None
        return np.asarray(self._lidar.scan(state[0], state[1], state[4]), dtype=np.float32)

    @staticmethod
    def agent_command(env, action) -> tuple:
        """(steer [rad], speed [m/s]) the agent asks for with ``action``, computed as the supervised
        step computes it (so a replay checks exactly the same numbers)."""
        base = env.unwrapped
        supervisor = supervisor_of(env)
        speed = float(supervisor.speed) if supervisor is not None else float(base.speed)
        return normalised_steer(action) * float(base.max_steer), speed

    # ---- messages --------------------------------------------------------------------------
    def _header(self, t: float, frame_id: str):
        return make_header(t, frame_id)

    def write_step(self, t: float, step: int, inputs: StepInputs, decision: dict) -> None:
        """One step's four messages at time ``t``; ``decision``: the Decision fields beyond
        header, state, pending steer and observation (``episode``, ``status``, ... ``progress``)."""
        T, w, ns = self._types, self.writer, stamp_ns(t)
        s = inputs.state
        amin, ainc, rmax = self._angles
        ranges = inputs.ranges
        w.write(SCAN_TOPIC, T[SCAN_TYPE](
            header=self._header(t, "laser"), angle_min=amin, angle_max=amin + ainc * (len(ranges) - 1),
            angle_increment=ainc, time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=rmax,
            ranges=ranges, intensities=np.zeros(0, np.float32)), ns, step)
        w.write(ODOM_TOPIC, self.odometry(t, s), ns, step)
        w.write(DRIVE_TOPIC, T[DRIVE_TYPE](
            header=self._header(t, "base_link"),
            drive=T["ackermann_msgs/msg/AckermannDrive"](
                steering_angle=float(decision["applied_steer"]), steering_angle_velocity=0.0,
                speed=float(decision["applied_speed"]), acceleration=0.0, jerk=0.0)), ns, step)
        w.write(DECISION_TOPIC, T[DECISION_TYPE](
            header=self._header(t, "map"), step=int(step), state=np.asarray(s, dtype=np.float64),
            pending_steer=float(inputs.pending_steer), observation=inputs.observation, **decision), ns, step)

    def odometry(self, t: float, s) -> object:
        """``nav_msgs/msg/Odometry`` of the 7-D state ``s`` in the map frame."""
        T = self._types
        qx, qy, qz, qw = yaw_to_quaternion(float(s[4]))
        v, beta = float(s[3]), float(s[6])
        vec = T["geometry_msgs/msg/Vector3"]
        return T[ODOMETRY_TYPE](
            header=self._header(t, "map"), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(s[0]), y=float(s[1]), z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)),
                covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(x=v * math.cos(beta), y=v * math.sin(beta), z=0.0),
                                                   angular=vec(x=0.0, y=0.0, z=float(s[5]))),
                covariance=np.zeros(36)))

    def write_event(self, t: float, step: int, episode: int, kind: str, *, count: int = 1,
                    critic_loss: float = math.nan, actor_loss: float = math.nan, detail: str = "") -> None:
        self.writer.write(EVENT_TOPIC, self._types[EVENT_TYPE](
            header=self._header(t, "map"), step=int(step), episode=int(episode), kind=kind, count=int(count),
            critic_loss=float(critic_loss), actor_loss=float(actor_loss), detail=detail), stamp_ns(t), step)

    def step_events(self, t: float, step: int, decision: dict, lap_completed: bool = False) -> None:
        """The events a step's decision implies: intervention / no_safe_action, crash, lap, episode end."""
        ep = int(decision["episode"])
        if decision["intervened"]:
            self.write_event(t, step, ep, "intervention", detail=decision["status"])
        if decision["status"] == "no_safe_action":
            self.write_event(t, step, ep, "no_safe_action")
        if decision["collision"]:
            self.write_event(t, step, ep, "crash")
        if lap_completed:
            self.write_event(t, step, ep, "lap", detail=str(decision["laps"]))
        if decision["terminated"] or decision["truncated"]:
            self.write_event(t, step, ep, "episode_end", detail="terminated" if decision["terminated"] else "truncated")

    def flush(self) -> int:
        return self.writer.flush()

    def close(self) -> None:
        self.writer.close()
