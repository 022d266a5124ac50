"""ros2 launch supsafe_ros supsafe_train.launch.py [role:=train|drive] [NAME:=VALUE ...]

Starts the supsafe node (supsafe.ros2.node; the supsafe Python package must be installed in the ROS
Python) with every node parameter as a launch argument: `ros2 launch supsafe_ros
supsafe_train.launch.py --show-args` lists them with their defaults, which are the node's
(supsafe.ros2.node.DEFAULTS; tests/python/ros2/test_launch_file.py keeps the two equal). In the
F1Tenth simulator bridge use odom_topic:=/ego_racecar/odom.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# (name, default, type, description): every parameter the node declares, in its order.
PARAMETERS = (
    ("scan_topic", "/scan", str, "sensor_msgs/LaserScan"),
    ("odom_topic", "/pf/pose/odom", str, "nav_msgs/Odometry (/ego_racecar/odom in the F1Tenth simulator)"),
    ("drive_topic", "/drive", str, "ackermann_msgs/AckermannDriveStamped"),
    ("map", "lab65", str, "shipped map name or map_server yaml"),
    ("kernel", "", str, "kernel file (empty: build or load the cached car kernel)"),
    ("kernel_profile", "robust", str, "robust or paper"),
    ("max_speed", "0.0", float, "> 0: a kernel of (steering, speed) modes up to it, the car's speed (0: constant)"),
    ("speeds", "0", int, "speed levels of the max_speed kernel (0: one per 0.5 m/s)"),
    ("mu", "0.0", float, "floor friction the kernel assumes (0: the car model's 0.523)"),
    ("modes", "0", int, "steering levels of the kernel (0: the profile's)"),
    ("speed", "2.0", float, "speed [m/s]"),
    ("schedule", "continuous", str, "continuous (never stops) or paper (stop every 20 steps to train)"),
    ("updates_per_tick", "20", int, "continuous schedule: TD3 updates granted per tick"),
    ("batch_size", "40", int, "TD3 batch size"),
    ("deadline_ms", "20.0", float, "the agent's action is dropped when it would end later than this into the tick"),
    ("watchdog_s", "0.2", float, "a scan or pose older than this stops the car"),
    ("rate_hz", "10.0", float, "control ticks per second"),
    ("agent", "", str, "checkpoint to start from (required for drive)"),
    ("out_dir", "supsafe_run", str, "checkpoints and logs"),
    ("checkpoint_every_s", "30.0", float, "checkpoint period while training (0: only at shutdown)"),
    ("stamp_source", "header", str, "header (message stamps) or arrival (receive times)"),
    ("use_twist", "auto", str, "auto, always or never: the odometry twist as the measured speed"),
    ("predict_pose", "true", bool, "roll late poses forward to the tick's time"),
    ("seed", "0", int, "seed of a new agent"),
    ("frame_id", "base_link", str, "frame of the drive messages"),
    ("trainer_mode", "thread", str, "thread or process: where the TD3 updates run"),
    ("gc_mode", "manual", str, "manual (collect right after each command) or auto"),
    ("realtime_priority", "0", int, "SCHED_FIFO priority of the node's thread (0: leave it)"),
    ("lock_memory", "false", bool, "mlockall while spinning"),
    ("scan_qos", "sensor_data", str, "sensor_data, reliable or best_effort"),
    ("odom_qos", "reliable", str, "reliable (the particle filter publishes reliably) or sensor_data, best_effort"),
    ("drive_qos", "reliable", str, "reliable (the ackermann mux subscribes reliably) or best_effort"),
    ("drive_rate_hz", "20.0", float, "each tick's command is sent again at this rate (>= 4 per mux timeout)"),
    ("mux_timeout_s", "0.2", float, "the ackermann mux's input timeout"),
    ("tick_on", "timer", str, "timer (every period) or scan (right after a fresh scan)"),
)


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument("role", default_value="train",
                                  description="train (online, under the supervisor) or drive (a trained agent)")]
    args += [DeclareLaunchArgument(name, default_value=default, description=text)
             for name, default, _, text in PARAMETERS]
    params = {name: ParameterValue(LaunchConfiguration(name), value_type=kind) for name, _, kind, _ in PARAMETERS}
    node = Node(package="supsafe_ros", executable=LaunchConfiguration("role"), name="supsafe", output="screen",
                parameters=[params])
    return LaunchDescription(args + [node])
