"""`supsafe ros2 train|drive`: the ROS 2 node (online training on the car, or supervised driving of a
trained agent). Needs ROS 2's rclpy; without it the command says so in one line."""

from __future__ import annotations

import argparse

# CLI option -> node parameter (the rest are set with --ros-args -p name:=value)
_OPTIONS = (
    ("--map", "map", str, "shipped map name or map_server yaml (default lab65)"),
    ("--kernel", "kernel", str, "kernel file (default: build or load the cached car kernel)"),
    ("--kernel-profile", "kernel_profile", str, "robust (default) or paper"),
    ("--speed", "speed", float, "speed [m/s] (default 2.0)"),
    ("--schedule", "schedule", str, "continuous (default) or paper"),
    ("--updates-per-tick", "updates_per_tick", int, "continuous schedule: updates per tick (default 20)"),
    ("--agent", "agent", str, "checkpoint to start from (required for drive)"),
    ("--out", "out_dir", str, "run directory for checkpoints and logs (default supsafe_run)"),
    ("--scan-topic", "scan_topic", str, "LaserScan topic (default /scan)"),
    ("--odom-topic", "odom_topic", str, "Odometry topic (default /pf/pose/odom; /ego_racecar/odom in the F1Tenth sim)"),
    ("--drive-topic", "drive_topic", str, "AckermannDriveStamped topic (default /drive)"),
    ("--seed", "seed", int, "agent seed (default 0)"),
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("ros2", help="the ROS 2 node: train online on the car, or drive a trained agent")
    roles = parser.add_subparsers(dest="role", metavar="ROLE")
    roles.required = True
    for role, text in (("train", "train a TD3 agent online under the supervisor (the car never stops)"),
                       ("drive", "drive a trained agent under the supervisor, without training")):
        p = roles.add_parser(role, help=text, description=f"{text}. Other node parameters: --ros-args -p NAME:=VALUE "
                             "(see supsafe.ros2.node.DEFAULTS).")
        for flag, _, kind, help_text in _OPTIONS:
            p.add_argument(flag, type=kind, default=None, help=help_text)
        p.add_argument("ros_args", nargs=argparse.REMAINDER, help="--ros-args ... passed to rclpy")
        p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..ros2.node import _require_rclpy, run_node

    _require_rclpy()  # one clear line when ROS 2 is missing
    overrides = {param: getattr(args, flag.lstrip("-").replace("-", "_")) for flag, param, _, _ in _OPTIONS}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return run_node(args.role, overrides, ros_args=args.ros_args or None)
