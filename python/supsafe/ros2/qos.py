"""The node's quality of service, named and checked without ROS.

A ROS 2 subscription hears a publisher only when their QoS are compatible ("requested vs offered"):
a **reliable subscriber never receives from a best-effort publisher** (no error, no data: ``ros2
topic info -v`` shows the mismatch), while a best-effort subscriber hears both kinds. So a
subscription that must work with any publisher is best effort, and a publisher that must reach any
subscriber is reliable. The profiles here (:data:`QOS_PROFILES`) are what the rclpy node and the DDS
transport (:mod:`supsafe.ros2.dds`) both build their QoS from.

What the F1Tenth stack uses (read from its sources): the particle filter (``f1tenth/particle_filter``)
publishes ``/pf/pose/odom`` with rclpy's default for a depth of 1 — **reliable**, volatile, keep
last 1 — once per odometry message it receives (:data:`PARTICLE_FILTER_POSE`); the ackermann mux
(``f1tenth/ackermann_mux``) subscribes its inputs (``/drive``) with ``SystemDefaultsQoS`` —
reliable — and drops an input whose last message arrived more than its timeout ago (0.2 s in the
F1Tenth configuration; :data:`ACKERMANN_MUX_DRIVE`). A LiDAR driver publishes with the sensor-data
profile (best effort) or reliably (the F1Tenth gym bridge): the scan subscription is best effort by
default, which hears either.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import SupsafeError

__all__ = ["QosSpec", "QOS_PROFILES", "PARTICLE_FILTER_POSE", "ACKERMANN_MUX_DRIVE", "qos_profile", "receives"]

RELIABILITIES = ("reliable", "best_effort")


@dataclass(frozen=True)
class QosSpec:
    """Reliability, keep-last depth and durability (always volatile here: no late joiner needs an
    old scan or command)."""

    reliability: str
    depth: int
    durability: str = "volatile"

    def __post_init__(self) -> None:
        if self.reliability not in RELIABILITIES:
            raise SupsafeError(f"reliability must be one of {RELIABILITIES}, got {self.reliability!r}")
        if not (isinstance(self.depth, int) and self.depth >= 1):
            raise SupsafeError(f"QoS depth must be an integer >= 1, got {self.depth!r}")


#: The names the node's ``scan_qos``, ``odom_qos`` and ``drive_qos`` parameters take:
#: ``sensor_data`` is ROS 2's sensor-data profile (best effort, keep last 5), ``reliable`` rclpy's
#: default for a depth of 10, ``best_effort`` the same depth, best effort.
QOS_PROFILES: dict = {
    "sensor_data": QosSpec("best_effort", 5),
    "reliable": QosSpec("reliable", 10),
    "best_effort": QosSpec("best_effort", 10),
}

#: What the F1Tenth particle filter publishes ``/pf/pose/odom`` with.
PARTICLE_FILTER_POSE = QosSpec("reliable", 1)
#: What the F1Tenth ackermann mux subscribes ``/drive`` with (the rmw's system default).
ACKERMANN_MUX_DRIVE = QosSpec("reliable", 10)


def qos_profile(name: str, parameter: str = "qos") -> QosSpec:
    """The :class:`QosSpec` of a profile name (``parameter`` names the setting in the error)."""
    try:
        return QOS_PROFILES[name]
    except (KeyError, TypeError):
        raise SupsafeError(f"parameter {parameter} must be one of {', '.join(QOS_PROFILES)}, got {name!r}") from None


def receives(publisher: QosSpec, subscriber: QosSpec) -> bool:
    """Whether a subscriber with this QoS hears a publisher with that one (DDS's requested-vs-offered
    rule for reliability; both are volatile here)."""
    return not (subscriber.reliability == "reliable" and publisher.reliability == "best_effort")
