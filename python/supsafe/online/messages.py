"""ROS 2 messages <-> numpy, as plain functions on duck-typed objects.

The functions read and write only the fields of the ROS message types they name, so they work on
real rclpy messages and on any object with the same attributes — the real-time simulator driver and
the tests use :func:`make_laser_scan`, :func:`make_odometry` and :func:`make_drive`, which build such
objects without ROS. Nothing here imports rclpy.

- ``sensor_msgs/LaserScan`` -> the agent's observation: :func:`scan_to_observation` picks ``beams``
  beams evenly spaced over the field of view *by angle* (so a real 1081-beam Hokuyo and the
  simulator's 1080-beam pattern give the same directions), replaces an invalid return (NaN, inf,
  outside [range_min, range_max] — a dropout) by the nearest valid beam within ``window`` beams, or
  by range_max when there is none (no echo = nothing seen), and scales by ``range_scale`` into
  [0, 1] (float32).
- ``nav_msgs/Odometry`` -> pose and twist: :func:`odometry_to_pose`.
- ``ackermann_msgs/AckermannDriveStamped`` <-> (steer, speed): :func:`make_drive`,
  :func:`drive_to_command`.
- ``builtin_interfaces/Time`` <-> seconds: :func:`stamp_to_seconds`, :func:`seconds_to_stamp`.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, Callable

import numpy as np

from ..errors import SupsafeError

__all__ = [
    "stamp_to_seconds",
    "seconds_to_stamp",
    "yaw_to_quaternion",
    "quaternion_to_yaw",
    "observation_indices",
    "select_beams",
    "scan_to_observation",
    "ranges_to_observation",
    "odometry_to_pose",
    "make_laser_scan",
    "make_odometry",
    "make_drive",
    "drive_to_command",
]

_NS = 1_000_000_000


# ---------------------------------------------------------------------------------------------
# time


def stamp_to_seconds(stamp: Any) -> float:
    """``builtin_interfaces/Time`` (``sec``, ``nanosec``) -> seconds."""
    try:
        return int(stamp.sec) + int(stamp.nanosec) / _NS
    except (AttributeError, TypeError, ValueError):
        raise SupsafeError(f"not a builtin_interfaces/Time (sec, nanosec): {stamp!r}") from None


def seconds_to_stamp(t: float, out: Any = None) -> Any:
    """Seconds -> a Time-like object (``out`` filled in place when given, e.g. a message's
    ``header.stamp``). Negative times keep ``nanosec`` in [0, 1e9) as ROS does."""
    t = float(t)
    if not math.isfinite(t):
        raise SupsafeError(f"a stamp must be finite, got {t!r}")
    total = int(round(t * _NS))
    sec, nsec = divmod(total, _NS)
    if out is None:
        out = SimpleNamespace(sec=0, nanosec=0)
    out.sec = int(sec)
    out.nanosec = int(nsec)
    return out


# ---------------------------------------------------------------------------------------------
# orientation


def yaw_to_quaternion(yaw: float) -> tuple:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    h = 0.5 * float(yaw)
    return 0.0, 0.0, math.sin(h), math.cos(h)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z, in (-π, π]) of a quaternion (any norm > 0)."""
    n = x * x + y * y + z * z + w * w
    if not (n > 0.0 and math.isfinite(n)):
        raise SupsafeError(f"quaternion must be finite and non-zero, got ({x}, {y}, {z}, {w})")
    # Both arguments scale with the norm, so no normalisation is needed.
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


# ---------------------------------------------------------------------------------------------
# scans


def observation_indices(num_ranges: int, angle_min: float, angle_increment: float, beams: int = 20,
                        fov: float = 4.7) -> np.ndarray:
    """Indices of the ``beams`` ranges nearest to the angles evenly spaced over ``fov`` (centred on
    the scan's 0 angle, both ends included), clipped to the scan (int64)."""
    if not (isinstance(beams, (int, np.integer)) and beams >= 1):
        raise SupsafeError(f"beams must be a positive integer, got {beams!r}")
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment) and angle_increment != 0.0):
        raise SupsafeError(f"scan angles must be finite with a non-zero increment, got angle_min={angle_min}, "
                           f"angle_increment={angle_increment}")
    angles = np.array([0.0]) if beams == 1 else np.linspace(-fov / 2.0, fov / 2.0, beams)
    idx = np.rint((angles - angle_min) / angle_increment).astype(np.int64)
    return np.clip(idx, 0, num_ranges - 1)


def _window_order(window: int) -> np.ndarray:
    order = [0]
    for d in range(1, window + 1):
        order += [-d, d]
    return np.array(order, dtype=np.int64)


def select_beams(ranges, indices, window: int = 2, range_min: float = 0.0, range_max: float = 30.0) -> np.ndarray:
    """Range of each beam in ``indices``: its own when valid (finite, in [range_min, range_max]),
    else the nearest valid one within ``window`` beams (the lower index first at equal distance),
    else ``range_max``. float64."""
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if r.size == 0:
        raise SupsafeError("the scan has no ranges")
    if window < 0:
        raise SupsafeError(f"window must be >= 0, got {window}")
    cand = np.clip(idx[:, None] + _window_order(int(window))[None, :], 0, r.size - 1)
    vals = r[cand]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(vals) & (vals >= range_min) & (vals <= range_max)
    first = np.argmax(valid, axis=1)
    out = vals[np.arange(len(idx)), first]
    out[~valid.any(axis=1)] = range_max
    return out


def ranges_to_observation(ranges, indices, range_scale: float = 10.0, window: int = 2, range_min: float = 0.0,
                          range_max: float = 30.0) -> np.ndarray:
    """:func:`select_beams`, then range / range_scale clipped to [0, 1] as float32 (the simulator's
    observation formula)."""
    if not (range_scale > 0 and math.isfinite(range_scale)):
        raise SupsafeError(f"range_scale must be a positive number, got {range_scale!r}")
    v = select_beams(ranges, indices, window, range_min, range_max) * (1.0 / range_scale)
    return np.clip(v, 0.0, 1.0).astype(np.float32)


def _scan_fields(msg: Any):
    try:
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        return (ranges, float(msg.angle_min), float(msg.angle_increment), float(msg.range_min),
                float(msg.range_max), stamp_to_seconds(msg.header.stamp))
    except (AttributeError, TypeError, ValueError) as exc:
        raise SupsafeError(f"not a sensor_msgs/LaserScan: {exc}") from None


def scan_to_observation(msg: Any, beams: int = 20, fov: float = 4.7, range_scale: float = 10.0,
                        window: int = 2) -> tuple:
    """``sensor_msgs/LaserScan`` -> ``(observation float32 [beams], stamp seconds)``."""
    ranges, amin, ainc, rmin, rmax, stamp = _scan_fields(msg)
    if ranges.size == 0:
        raise SupsafeError("LaserScan has no ranges")
    if not (math.isfinite(rmax) and rmax > 0):
        raise SupsafeError(f"LaserScan.range_max must be a positive number, got {rmax}")
    idx = observation_indices(ranges.size, amin, ainc, beams, fov)
    return ranges_to_observation(ranges, idx, range_scale, window, max(rmin, 0.0), rmax), stamp


def make_laser_scan(ranges, angle_min: float, angle_increment: float, range_min: float, range_max: float,
                    stamp: float, frame_id: str = "laser", msg_type: Callable[[], Any] | None = None) -> Any:
    """A LaserScan (``msg_type()`` when given, e.g. ``sensor_msgs.msg.LaserScan``; else a plain
    object with the same fields)."""
    msg = msg_type() if msg_type is not None else SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id=""))
    seconds_to_stamp(stamp, msg.header.stamp)
    msg.header.frame_id = frame_id
    msg.angle_min = float(angle_min)
    msg.angle_increment = float(angle_increment)
    msg.angle_max = float(angle_min + angle_increment * (len(ranges) - 1))
    msg.time_increment = 0.0
    msg.scan_time = 0.0
    msg.range_min = float(range_min)
    msg.range_max = float(range_max)
    r = np.asarray(ranges, dtype=np.float32)
    msg.ranges = r.tolist() if msg_type is not None else r
    msg.intensities = [] if msg_type is not None else np.zeros(0, np.float32)
    return msg


# ---------------------------------------------------------------------------------------------
# odometry


def odometry_to_pose(msg: Any) -> dict:
    """``nav_msgs/Odometry`` -> ``stamp``, ``x``, ``y``, ``yaw``, ``vx``, ``vy`` (body frame, the
    twist's child frame), ``yaw_rate``, ``speed`` (|v|, signed by vx) and ``slip`` (atan2(vy, vx),
    0 below 0.1 m/s) and ``has_twist`` (False when the twist is all zeros, as a particle filter
    publishes it: then the speed is not measured)."""
    try:
        p = msg.pose.pose.position
        q = msg.pose.pose.orientation
        tw = msg.twist.twist
        x, y = float(p.x), float(p.y)
        yaw = quaternion_to_yaw(float(q.x), float(q.y), float(q.z), float(q.w))
        vx, vy, wz = float(tw.linear.x), float(tw.linear.y), float(tw.angular.z)
        stamp = stamp_to_seconds(msg.header.stamp)
    except (AttributeError, TypeError, ValueError) as exc:
        raise SupsafeError(f"not a nav_msgs/Odometry: {exc}") from None
    values = (x, y, yaw, vx, vy, wz)
    if not all(math.isfinite(v) for v in values):
        raise SupsafeError(f"Odometry contains non-finite values: {values}")
    speed = math.copysign(math.hypot(vx, vy), vx) if vx != 0.0 else math.hypot(vx, vy)
    slip = math.atan2(vy, vx) if abs(vx) >= 0.1 else 0.0
    if vx < 0.0 and abs(vx) >= 0.1:
        slip = math.atan2(-vy, -vx)  # reversing: slip relative to the direction of travel
    return {"stamp": stamp, "x": x, "y": y, "yaw": yaw, "vx": vx, "vy": vy, "yaw_rate": wz, "speed": speed,
            "slip": slip, "has_twist": any(v != 0.0 for v in (vx, vy, wz))}


def make_odometry(x: float, y: float, yaw: float, stamp: float, vx: float = 0.0, vy: float = 0.0,
                  yaw_rate: float = 0.0, frame_id: str = "map", child_frame_id: str = "base_link",
                  msg_type: Callable[[], Any] | None = None) -> Any:
    """An Odometry (``msg_type()`` when given; else a plain object with the same fields)."""
    if msg_type is not None:
        msg = msg_type()
    else:
        vec = lambda: SimpleNamespace(x=0.0, y=0.0, z=0.0)  # noqa: E731
        msg = SimpleNamespace(
            header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id=""),
            child_frame_id="",
            pose=SimpleNamespace(pose=SimpleNamespace(position=vec(),
                                                      orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0)),
                                 covariance=[0.0] * 36),
            twist=SimpleNamespace(twist=SimpleNamespace(linear=vec(), angular=vec()), covariance=[0.0] * 36),
        )
    seconds_to_stamp(stamp, msg.header.stamp)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    msg.pose.pose.position.z = 0.0
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    msg.twist.twist.linear.x = float(vx)
    msg.twist.twist.linear.y = float(vy)
    msg.twist.twist.angular.z = float(yaw_rate)
    return msg


# ---------------------------------------------------------------------------------------------
# drive commands


def make_drive(steer: float, speed: float, stamp: float, frame_id: str = "base_link",
               msg_type: Callable[[], Any] | None = None) -> Any:
    """An AckermannDriveStamped with ``drive.steering_angle`` and ``drive.speed`` set (the rates
    and acceleration 0: the car's controllers' defaults)."""
    steer, speed = float(steer), float(speed)
    if not (math.isfinite(steer) and math.isfinite(speed)):
        raise SupsafeError(f"drive command must be finite, got steer={steer}, speed={speed}")
    if msg_type is not None:
        msg = msg_type()
    else:
        msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id=""),
                              drive=SimpleNamespace(steering_angle=0.0, steering_angle_velocity=0.0, speed=0.0,
                                                    acceleration=0.0, jerk=0.0))
    seconds_to_stamp(stamp, msg.header.stamp)
    msg.header.frame_id = frame_id
    msg.drive.steering_angle = steer
    msg.drive.speed = speed
    return msg


def drive_to_command(msg: Any) -> tuple:
    """AckermannDriveStamped -> ``(steer, speed, stamp)``."""
    try:
        steer, speed = float(msg.drive.steering_angle), float(msg.drive.speed)
        stamp = stamp_to_seconds(msg.header.stamp)
    except (AttributeError, TypeError, ValueError) as exc:
        raise SupsafeError(f"not an ackermann_msgs/AckermannDriveStamped: {exc}") from None
    if not (math.isfinite(steer) and math.isfinite(speed)):
        raise SupsafeError(f"drive command must be finite, got steer={steer}, speed={speed}")
    return steer, speed, stamp
