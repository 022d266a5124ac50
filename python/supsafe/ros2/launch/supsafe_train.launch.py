"""ros2 launch supsafe_ros supsafe_train.launch.py [role:=train|drive] [map:=lab65] [schedule:=continuous]
[speed:=2.0] [odom_topic:=/pf/pose/odom] [scan_topic:=/scan] [drive_topic:=/drive] [agent:=] [kernel:=]
[out_dir:=supsafe_run]

Starts the supsafe node (supsafe.ros2.node) with these parameters; the others keep their defaults
(supsafe.ros2.node.DEFAULTS). In the F1Tenth simulator bridge use odom_topic:=/ego_racecar/odom.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

_ARGS = (
    ("role", "train", "train (online, under the supervisor) or drive (a trained agent)"),
    ("map", "lab65", "shipped map name or map_server yaml"),
    ("schedule", "continuous", "continuous (never stops) or paper (stop every 20 steps to train)"),
    ("speed", "2.0", "speed [m/s]"),
    ("scan_topic", "/scan", "sensor_msgs/LaserScan"),
    ("odom_topic", "/pf/pose/odom", "nav_msgs/Odometry (/ego_racecar/odom in the F1Tenth simulator)"),
    ("drive_topic", "/drive", "ackermann_msgs/AckermannDriveStamped"),
    ("agent", "", "checkpoint to start from (required for drive)"),
    ("kernel", "", "kernel file (empty: build or load the cached car kernel)"),
    ("out_dir", "supsafe_run", "checkpoints and logs"),
)


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in _ARGS]
    c = {name: LaunchConfiguration(name) for name, _, _ in _ARGS}
    params = {name: c[name] for name, _, _ in _ARGS if name not in ("role", "speed")}
    params["speed"] = ParameterValue(c["speed"], value_type=float)
    node = Node(package="supsafe_ros", executable=c["role"], name="supsafe", output="screen", parameters=[params])
    return LaunchDescription(args + [node])
