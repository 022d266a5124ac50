"""`supsafe bag check`: a recorded drive (a rosbag2 bag, MCAP or sqlite3, or a ROS 1 bag) checked
against the kernel offline (supsafe.logs.bag_check)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import SupsafeError
from . import format as fmt
from .options import (
    MAP_HELP,
    add_despeckle,
    add_force,
    add_json,
    add_kernel_options,
    add_map,
    despeckle_option,
    load_kernel_option,
    refuse_to_replace,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bag", help="recorded drives (ROS bags): check them against the kernel")
    commands = parser.add_subparsers(dest="bag_command", metavar="COMMAND")
    commands.required = True
    p = commands.add_parser(
        "check",
        help="would the supervisor have accepted each drive command of a bag; where it would have intervened",
        description="Reads a rosbag2 bag (a directory with metadata.yaml, MCAP or sqlite3 storage), a ROS 1 .bag "
        "or an .mcap file, takes its poses (nav_msgs/msg/Odometry), drive commands "
        "(ackermann_msgs/msg/AckermannDriveStamped) and scans (sensor_msgs/msg/LaserScan), picked by type, and "
        "checks every command with the supervisor. A supsafe recording (--log-format mcap) is replayed from the "
        "exact states its supervisor checked; a car's bag from states rebuilt from the poses and the commands. "
        "With --json the last line is one JSON object (commands, accepted, interventions, outside_kernel, "
        "left_kernel, status_matches, ...).",
    )
    p.add_argument("bag", metavar="BAG", help="the bag: a rosbag2 directory, an .mcap file or a ROS 1 .bag file")
    add_map(p, default_text="the run's map when BAG is a training run directory", help=MAP_HELP)
    add_despeckle(p)
    add_kernel_options(p, profile_default=None,
                       profile_default_text="the run's, else robust; with --kernel: the file's")
    p.add_argument("-o", "--out", default=None, metavar="PNG",
                   help="write a picture of the drive over the map: interventions and kernel exits (default: none)")
    p.add_argument("--scan-topic", default=None, metavar="TOPIC", help="the LaserScan topic (default: by type)")
    p.add_argument("--pose-topic", default=None, metavar="TOPIC",
                   help="the Odometry topic (default: by type; /pf/pose/odom, then /odom, when there are several)")
    p.add_argument("--drive-topic", default=None, metavar="TOPIC",
                   help="the AckermannDriveStamped topic (default: by type; /drive when there are several)")
    p.add_argument("--reconstruct", action="store_true",
                   help="rebuild the states from poses and commands even when the bag has supsafe's decisions "
                   "(what a car's bag gets)")
    add_force(p)
    add_json(p)
    p.set_defaults(func=_check)


def _run_config(bag: Path):
    """The training run configuration beside a supsafe bag (None for any other bag)."""
    from ..rl.run_dir import CONFIG_FILE, load_run_config

    directory = bag if bag.is_dir() else bag.parent
    for d in (directory, directory.parent):  # a run directory, or an evaluation's bag inside one
        if (d / CONFIG_FILE).is_file():
            return load_run_config(d)
    return None


def _check(args: argparse.Namespace) -> int:
    from ..logs.bag_check import check_bag, plot_bag_check, select_topics
    from ..logs.bag_reader import Bag
    from ..safety.kernel_cache import get_kernel
    from ..safety.supervisor import make_supervisor
    from ..track.maps import load_map

    bag = Path(args.bag)
    if not bag.exists():
        raise SupsafeError(f"{bag}: no such bag")
    refuse_to_replace(args.out, args.force)
    with Bag(bag) as opened:  # a bag that cannot be checked fails before any kernel is built
        select_topics(opened, scan_topic=args.scan_topic, pose_topic=args.pose_topic, drive_topic=args.drive_topic,
                      reconstruct=args.reconstruct)
    config = _run_config(bag) if args.map is None or args.kernel_profile is None else None
    map_name = args.map or (config.map if config is not None else None)
    if map_name is None:
        raise SupsafeError(f"{bag}: give the map the drive was recorded on (--map)")
    despeckle = despeckle_option(args)
    if despeckle is None and config is not None and map_name == config.map:
        despeckle = config.despeckle
    track_map = load_map(map_name, despeckle=despeckle, require_centerline=True)
    if args.kernel is not None:
        kernel = load_kernel_option(args.kernel, track_map, args.kernel_profile)
    else:
        profile = args.kernel_profile or (config.kernel_profile if config is not None else "robust")
        kernel, _ = get_kernel(track_map, profile=profile,
                               cache_dir=config.kernel_cache_dir if config is not None else None)
    supervisor = make_supervisor(track_map, kernel)
    result = check_bag(bag, supervisor, kernel, scan_topic=args.scan_topic, pose_topic=args.pose_topic,
                       drive_topic=args.drive_topic, reconstruct=args.reconstruct)
    summary = result.summary()
    if args.out is not None:
        summary["png"] = str(plot_bag_check(result, track_map, args.out))
    if args.json:
        print(json.dumps(summary))
        return 0
    topics = ", ".join(f"{role} {t} ({summary['counts'][role]})" for role, t in summary["topics"].items() if t)
    print(f"{bag}: {fmt.count(summary['commands'], 'command')} checked ({result.method}; {topics}): "
          f"{summary['accepted']} accepted, {fmt.count(summary['interventions'], 'intervention')}, "
          f"{summary['outside_kernel']} outside the kernel ({len(summary['left_kernel'])} exits)")
    if summary["recorded_commands"]:
        print(f"the recording's own decisions: {summary['recorded_interventions']} interventions; "
              f"{summary['status_matches']} of {summary['recorded_commands']} statuses reproduced")
    if summary["skipped_before_pose"]:
        print(f"{fmt.count(summary['skipped_before_pose'], 'command')} before the first pose not checked")
    if args.out is not None:
        print(f"picture: {summary['png']}")
    return 0
