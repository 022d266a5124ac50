"""The ROS 2 message types of supsafe's bags, as a ``rosbags`` typestore: the standard ones
(``sensor_msgs/msg/LaserScan``, ``nav_msgs/msg/Odometry`` from rosbags' Humble store,
``ackermann_msgs/msg/AckermannDriveStamped`` from its published definition) and supsafe's own two,
``supsafe_msgs/msg/Decision`` (the supervisor's decision of one planner step, with the state it
checked) and ``supsafe_msgs/msg/TrainingEvent`` (interventions, episode ends, updates, ...).

Their definitions are written below in the ``.msg`` language and stored in every bag as ros2msg
schemas, so any ROS 2 decoder (the ``mcap`` reader with ``mcap-ros2-support``, rosbags, Foxglove)
reads them without a supsafe package installed. docs/logs.md describes every field.

``rosbags`` is an optional dependency (the ``mcap`` extra): it is imported here, and this module is
imported only by code that writes or reads bags.
"""

from __future__ import annotations

import functools
from typing import Any

from ..errors import SupsafeError

__all__ = ["SCAN_TYPE", "ODOMETRY_TYPE", "DRIVE_TYPE", "DECISION_TYPE", "EVENT_TYPE", "SUPSAFE_DEFINITIONS",
           "typestore", "message_definition", "missing_dependency"]

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
DRIVE_TYPE = "ackermann_msgs/msg/AckermannDriveStamped"
DECISION_TYPE = "supsafe_msgs/msg/Decision"
EVENT_TYPE = "supsafe_msgs/msg/TrainingEvent"

_ACKERMANN_DRIVE = """\
float32 steering_angle
float32 steering_angle_velocity
float32 speed
float32 acceleration
float32 jerk
"""

_ACKERMANN_DRIVE_STAMPED = """\
std_msgs/Header header
ackermann_msgs/AckermannDrive drive
"""

# Field names shared with the per-step log (supsafe.rl.step_log.LOG_COLUMNS) carry the same values,
# so that a run's log can be read back from its bag alone.
_DECISION = """\
# The supervisor's decision of one planner step (supsafe).
std_msgs/Header header
uint64 step
uint32 episode
string source
string status
string fallback
int32 mode
bool intervened
float64 agent_steer
float64 agent_speed
float64 applied_steer
float64 applied_speed
float64[7] state
float64 pending_steer
float32[] observation
float64 reward
bool terminated
bool truncated
bool collision
float64 x
float64 y
float64 yaw
float64 speed
uint32 laps
float64 progress
"""

_TRAINING_EVENT = """\
# Something that happened in a run (supsafe): intervention, no_safe_action, episode_end, crash, lap,
# update, lap_start.
std_msgs/Header header
uint64 step
uint32 episode
string kind
uint32 count
float64 critic_loss
float64 actor_loss
string detail
"""

#: supsafe's own and the non-Humble definitions: type name -> ``.msg`` text.
SUPSAFE_DEFINITIONS = {
    "ackermann_msgs/msg/AckermannDrive": _ACKERMANN_DRIVE,
    DRIVE_TYPE: _ACKERMANN_DRIVE_STAMPED,
    DECISION_TYPE: _DECISION,
    EVENT_TYPE: _TRAINING_EVENT,
}


def missing_dependency(exc: ImportError) -> SupsafeError:
    """The one-line error for a bag command without the ``mcap`` extra installed."""
    return SupsafeError(f"bags need the optional packages mcap, mcap-ros2-support and rosbags "
                        f"(pip install 'supsafe[mcap]'): {exc}")


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' ROS 2 Humble typestore with the types above registered (built once)."""
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError as exc:
        raise missing_dependency(exc) from None
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, text in SUPSAFE_DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of ``type_name``: its definition, then each nested type's after a
    line of ``=`` (the format rosbag2 and the ``mcap`` ROS 2 decoder read)."""
    text, _ = typestore().generate_msgdef(type_name, ros_version=2)
    return text
