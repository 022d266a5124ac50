"""`supsafe ros2 train|drive`: the ROS 2 node (online training on the car, or supervised driving of a
trained agent). Needs ROS 2's rclpy; without it the command says so in one line. The defaults the
help states are the node's (supsafe.ros2.node.DEFAULTS)."""

from __future__ import annotations

import argparse

from ..ros2.node import DEFAULTS
from .options import add_kernel_options, add_map, add_out, add_seed, int_option

# node-specific options: (flag, node parameter, type, metavar, help); the shared ones come from options.add_*
_OPTIONS = (
    ("--speed", "speed", float, "M_PER_S", "speed [m/s]"),
    ("--schedule", "schedule", str, "NAME", "continuous or paper"),
    ("--updates-per-tick", "updates_per_tick", int, "N", "continuous schedule: updates per tick"),
    ("--agent", "agent", str, "FILE", "checkpoint to start from; drive needs one"),
    ("--scan-topic", "scan_topic", str, "TOPIC", "LaserScan topic"),
    ("--odom-topic", "odom_topic", str, "TOPIC", "Odometry topic, /ego_racecar/odom in the F1Tenth sim"),
    ("--drive-topic", "drive_topic", str, "TOPIC", "AckermannDriveStamped topic"),
)

# argparse dest -> node parameter, for the shared options
_SHARED = {"map": "map", "kernel": "kernel", "kernel_profile": "kernel_profile", "out": "out_dir", "seed": "seed"}


def _default(param: str) -> str:
    value = DEFAULTS[param]
    return str(value) if value != "" else "none"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("ros2", help="the ROS 2 node: train online on the car, or drive a trained agent")
    roles = parser.add_subparsers(dest="role", metavar="ROLE")
    roles.required = True
    for role, text in (("train", "train a TD3 agent online under the supervisor (the car never stops)"),
                       ("drive", "drive a trained agent under the supervisor, without training")):
        p = roles.add_parser(role, help=text, description=f"{text}. Other node parameters: --ros-args -p NAME:=VALUE "
                             "(see supsafe.ros2.node.DEFAULTS).")
        add_map(p, default_text=_default("map"))
        add_kernel_options(p, profile_default=None, profile_default_text=_default("kernel_profile"))
        add_out(p, "run directory for checkpoints and logs", required=False, default_text=_default("out_dir"))
        add_seed(p, default=None, default_text=_default("seed"))
        for flag, param, kind, metavar, help_text in _OPTIONS:
            p.add_argument(flag, type=kind, default=None, metavar=metavar,
                           help=f"{help_text} (default: {_default(param)})")
        p.add_argument("ros_args", nargs=argparse.REMAINDER, help="--ros-args ... passed to rclpy")
        p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..ros2.node import run_node  # says in one line when ROS 2 is missing

    overrides = {param: getattr(args, dest) for dest, param in _SHARED.items()}
    overrides.update({param: getattr(args, flag.lstrip("-").replace("-", "_")) for flag, param, *_ in _OPTIONS})
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if "seed" in overrides:
        overrides["seed"] = int_option("seed", overrides["seed"], minimum=0)
    return run_node(args.role, overrides, ros_args=args.ros_args or None)
