"""ROS 2 on the wire without ROS: the node's message bridge over DDS itself (Eclipse Cyclone DDS,
the ``cyclonedds`` Python package, ``pip install supsafe[dds]``), with ROS 2's conventions — topic
``/scan`` is DDS topic ``rt/scan``, type ``sensor_msgs/msg/LaserScan`` is DDS type
``sensor_msgs::msg::dds_::LaserScan_``, samples are plain (XCDR1) CDR — so a ROS 2 node on
rmw_cyclonedds (or any rmw on the same DDS domain) and these processes hear each other.

- :mod:`supsafe.ros2.dds.idl` — the ROS 2 message definitions as Cyclone DDS IDL dataclasses;
- :mod:`supsafe.ros2.dds.transport` — participant, topics, QoS (:mod:`supsafe.ros2.qos`), loopback config;
- :mod:`supsafe.ros2.dds.node` — the node's loop over DDS: the session of :func:`supsafe.ros2.node.build_session`;
- :mod:`supsafe.ros2.dds.car` — a simulated car that publishes scans and poses and executes the drive commands;
- :mod:`supsafe.ros2.dds.wiretest` — both in two processes on the loopback interface, measured.

Importing this package needs nothing; its modules import ``cyclonedds``.
"""

from __future__ import annotations

__all__ = ["dds_available"]


def dds_available() -> bool:
    """Whether the ``cyclonedds`` package can be imported here."""
    try:
        import cyclonedds.domain  # noqa: F401
    except ImportError:
        return False
    return True
