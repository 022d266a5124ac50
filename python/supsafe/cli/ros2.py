"""`supsafe ros2 train|drive|wiretest`: the ROS 2 node (online training on the car, or supervised
driving of a trained agent), and the wire test that runs the node over DDS against a simulated car.
The node needs ROS 2's rclpy; without it the command says so in one line. The wire test needs the
``cyclonedds`` package (``pip install supsafe[dds]``), not ROS. The defaults the help states are the
node's (supsafe.ros2.node.DEFAULTS)."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import SupsafeError
from ..online.resume import resume_checkpoint, set_aside_session_logs
from ..ros2.node import DEFAULTS
from ..ros2.pacing import TICK_ON
from ..ros2.qos import QOS_PROFILES
from .options import (
    CAR_MAX_SPEED_HELP,
    CommandParser,
    add_json,
    add_kernel_options,
    add_map,
    add_modes,
    add_out,
    add_seed,
    add_speed_options,
    int_option,
    kernel_settings,
)

_BOTH, _TRAIN = ("train", "drive"), ("train",)
_QOS = tuple(QOS_PROFILES)

# node-specific options: (flag, node parameter, type, choices, metavar, help, roles); the shared ones come
# from options.add_*
_OPTIONS = (
    ("--speed", "speed", float, None, "M_PER_S", "speed [m/s]", _BOTH),
    ("--schedule", "schedule", str, ("continuous", "paper"), None, "training schedule", _TRAIN),
    ("--updates-per-tick", "updates_per_tick", int, None, "N", "continuous schedule: updates per tick", _TRAIN),
    ("--agent", "agent", str, None, "FILE", "checkpoint to start from", _TRAIN),
    ("--scan-topic", "scan_topic", str, None, "TOPIC", "LaserScan topic", _BOTH),
    ("--odom-topic", "odom_topic", str, None, "TOPIC", "Odometry topic, /ego_racecar/odom in the F1Tenth sim", _BOTH),
    ("--drive-topic", "drive_topic", str, None, "TOPIC", "AckermannDriveStamped topic", _BOTH),
    ("--scan-qos", "scan_qos", str, _QOS, None, "QoS of the scan subscription", _BOTH),
    ("--odom-qos", "odom_qos", str, _QOS, None, "QoS of the odometry subscription; a reliable subscription never "
     "hears a best-effort publisher", _BOTH),
    ("--drive-qos", "drive_qos", str, _QOS, None, "QoS of the drive publisher; the ackermann mux subscribes "
     "reliably", _BOTH),
    ("--tick-on", "tick_on", str, TICK_ON, None, "what starts a tick: the node's timer, or a fresh scan", _BOTH),
)

# argparse dest -> node parameter, for the shared options
_SHARED = {"map": "map", "kernel": "kernel", "kernel_profile": "kernel_profile", "out": "out_dir", "seed": "seed"}


def _default(param: str) -> str:
    value = DEFAULTS[param]
    return str(value) if value != "" else "none"


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


#: Where rclpy's arguments start, on supsafe's command line as on ``ros2 run``'s.
ROS_ARGS_FLAG = "--ros-args"


class RoleParser(CommandParser):
    """The parser of a ros2 role. With ``takes_ros_args``, everything from the first ``--ros-args`` on is rclpy's
    and never reaches argparse (which would call ``-p`` unrecognized), so ``--ros-args -p NAME:=VALUE`` works
    as ``ros2 run`` takes it, and ``-- --ros-args ...`` too; ``ros_args`` is then exactly what rclpy gets."""

    def __init__(self, *args, takes_ros_args: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.takes_ros_args = takes_ros_args

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        args = list(sys.argv[1:] if args is None else args)
        if not self.takes_ros_args:
            return super().parse_known_args(args, namespace)
        cut = args.index(ROS_ARGS_FLAG) if ROS_ARGS_FLAG in args else len(args)
        parsed, extras = super().parse_known_args(args[:cut], namespace)
        before = [a for a in parsed.ros_args or () if a != "--"]  # the "--" that ended supsafe's options
        if before:
            self.error(f"unrecognized arguments: {' '.join(before)} (ROS arguments follow {ROS_ARGS_FLAG})")
        parsed.ros_args = args[cut:]
        return parsed, extras


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("ros2", help="the ROS 2 node: train online on the car, or drive a trained agent")
    roles = parser.add_subparsers(dest="role", metavar="ROLE", parser_class=RoleParser)
    roles.required = True
    for role, text in (("train", "train a TD3 agent online under the supervisor (the car never stops)"),
                       ("drive", "drive a trained agent under the supervisor, without training")):
        p = roles.add_parser(role, help=text, description=f"{text}. Other node parameters: --ros-args -p NAME:=VALUE "
                             "(see supsafe.ros2.node.DEFAULTS).", takes_ros_args=True)
        add_map(p, default_text=_default("map"))
        add_kernel_options(p, profile_default=None, profile_default_text=_default("kernel_profile"))
        add_speed_options(p, default_text="the constant-speed kernel at --speed", help=CAR_MAX_SPEED_HELP)
        add_modes(p)
        add_out(p, "run directory for checkpoints and logs" if role == "train" else "run directory for the logs",
                required=False, default_text=_default("out_dir"))
        if role == "train":
            add_seed(p, default=None, default_text=_default("seed"))
            p.add_argument("--resume", action="store_true",
                           help="continue the run in the run directory (-o) from its last checkpoint.pt: the agent "
                           "and its replay buffer (refused when it has none; not with --agent)")
        else:
            p.add_argument("--agent", required=True, metavar="FILE",
                           help="the trained agent: agent.pt or checkpoint.pt")
        for flag, param, kind, choices, metavar, help_text, where in _OPTIONS:
            if role in where:
                p.add_argument(flag, type=kind, choices=choices, default=None, metavar=metavar,
                               help=f"{help_text} (default: {_default(param)})")
        p.add_argument("ros_args", nargs=argparse.REMAINDER, metavar="--ros-args ...",
                       help="the rest of the line goes to rclpy, e.g. --ros-args -p NAME:=VALUE -p ... (after the "
                       "other options; also after --)")
        p.set_defaults(func=_run)
    w = roles.add_parser("wiretest", help="the node over DDS against a simulated car, on the loopback interface",
                         description="Run a simulated car (scans at 40 Hz, particle-filter poses) and the supervised "
                         "trainer's node in two processes that talk ROS 2 over DDS on the loopback interface "
                         "(needs the cyclonedds package: pip install supsafe[dds]); print the scan-to-drive "
                         "latency, missed deadlines and the checks of the commands.")
    w.add_argument("--seconds", type=float, default=10.0, metavar="S", help="measured seconds (default: 10.0)")
    w.add_argument("--warmup", type=float, default=1.0, metavar="S",
                   help="seconds from the car's start not counted (default: 1.0)")
    add_map(w, default="lab17")
    add_kernel_options(w, profile_default=None, profile_default_text="paper; with --max-speed: robust")
    add_speed_options(w, default_text="the constant-speed kernel at 2 m/s", help=CAR_MAX_SPEED_HELP)
    add_modes(w)
    w.add_argument("--tick-on", choices=TICK_ON, default="scan", help="what starts a tick (default: scan)")
    w.add_argument("--updates-per-tick", type=int, default=DEFAULTS["updates_per_tick"], metavar="N",
                   help=f"TD3 updates granted per tick (default: {DEFAULTS['updates_per_tick']})")
    w.add_argument("--pose-hz", type=float, default=30.0, metavar="HZ",
                   help="the particle filter's pose rate (default: 30.0)")
    w.add_argument("--interface", default="lo", metavar="NAME", help="network interface (default: lo)")
    add_json(w)
    w.set_defaults(func=_run_wiretest)


def _run(args: argparse.Namespace) -> int:
    from ..ros2.node import run_node  # says in one line when ROS 2 is missing

    dests = {**_SHARED, **{_dest(flag): param for flag, param, *_, where in _OPTIONS if args.role in where}}
    if args.role == "drive":
        dests.pop("seed")
        dests["agent"] = "agent"
    overrides = {param: getattr(args, dest) for dest, param in dests.items()}
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if "seed" in overrides:
        overrides["seed"] = int_option("seed", overrides["seed"], minimum=0)
    overrides.update(kernel_overrides(args))
    if getattr(args, "resume", False):
        run_dir = overrides.get("out_dir", DEFAULTS["out_dir"])
        overrides["agent"] = str(_resume_from(args, run_dir))
        set_aside_session_logs(run_dir)  # the resumed node writes its own at shutdown
    return run_node(args.role, overrides, ros_args=args.ros_args or None)


def _resume_from(args: argparse.Namespace, run_dir: str):
    """--resume: the run directory's last checkpoint, checked before ROS starts."""
    if args.agent is not None:
        raise SupsafeError("choose either --resume (the run directory's checkpoint) or --agent, not both")
    if any(a.startswith(("out_dir:=", "agent:=")) for a in args.ros_args or ()):
        raise SupsafeError("with --resume give the run directory with -o, not as a ROS parameter (out_dir, agent)")
    return resume_checkpoint(run_dir)


def kernel_overrides(args: argparse.Namespace) -> dict:
    """The node's kernel parameters from --max-speed, --speeds, --mu and --modes (the ones given)."""
    return {k: v for k, v in kernel_settings(args).items() if v is not None}


def _run_wiretest(args: argparse.Namespace) -> int:
    from ..ros2.dds import dds_available

    kernel = kernel_overrides(args)  # bad values: one line, before anything starts
    if args.kernel is not None:
        kernel["kernel"] = args.kernel
    if not dds_available():
        raise SupsafeError("supsafe ros2 wiretest needs the cyclonedds package: pip install supsafe[dds]")
    from ..ros2.dds.wiretest import run_wiretest

    updates = int_option("updates-per-tick", args.updates_per_tick, minimum=0)
    profile = args.kernel_profile or ("robust" if "max_speed" in kernel else "paper")
    result = run_wiretest(args.seconds, map_name=args.map, kernel_profile=profile,
                          tick_on=args.tick_on, pose_hz=args.pose_hz, warmup_s=args.warmup, interface=args.interface,
                          node_params={"updates_per_tick": updates, **kernel})
    ms = lambda v: "n/a" if v is None else f"{v:.2f} ms"  # noqa: E731
    print(f"{result['ticks']} ticks over DDS ({result['interface']}, domain {result['domain_id']}, tick on "
          f"{result['tick_on']}): scan-to-drive p50 {ms(result['scan_to_drive_p50_ms'])}, p99 "
          f"{ms(result['scan_to_drive_p99_ms'])}, max {ms(result['scan_to_drive_max_ms'])}; "
          f"{result['missed_deadlines']} missed deadlines, {result['ticks_lost']} ticks lost, "
          f"{result['commands_out_of_limits']} commands out of limits, longest drive gap "
          f"{ms(result['drive_gap_max_ms'])}; targets {'met' if result['targets_met'] else 'not met'}")
    if args.json:
        print(json.dumps(result, default=float))
    return 0
