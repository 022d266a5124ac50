"""`supsafe bag check` on bags that are not supsafe's: a car's rosbag2 (sqlite3) and ROS 1 bags with
F1Tenth topic names (picked by type), the state rebuilt from poses and commands; the one-line
errors for a bag without the needed topics, a malformed bag, a missing one; and an online run
recorded through the bridge, replayed exactly."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")

from lab17_fixtures import lab17_paper_kernel, lab17_track  # noqa: E402,F401 (fixtures: kernel, track)
from supsafe import _core  # noqa: E402
from supsafe.errors import SupsafeError  # noqa: E402
from supsafe.logs.bag_check import check_bag  # noqa: E402
from supsafe.logs.ros_types import DRIVE_TYPE, ODOMETRY_TYPE, SUPSAFE_DEFINITIONS, typestore  # noqa: E402
from supsafe.online.messages import yaw_to_quaternion  # noqa: E402


def _drive_along(track, n=60, period=0.1, speed=2.0):
    """Poses along the centerline at ``speed`` and a steering that follows it."""
    cl = track.centerline
    out = []
    for k in range(n):
        s = 0.5 + k * period * speed
        x, y = cl.point_at(s)
        out.append((k * period, float(x), float(y), float(cl.heading_at(s))))
    return out


def _write_rosbag2(path, track, storage="sqlite3", odom_topics=("/pf/pose/odom", "/odom"), drive_topic="/drive"):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = typestore()
    T = ts.types
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {t: w.add_connection(t, ODOMETRY_TYPE, typestore=ts) for t in odom_topics}
        drive = w.add_connection(drive_topic, DRIVE_TYPE, typestore=ts) if drive_topic else None
        for t, x, y, yaw in _drive_along(track):
            ns = int(round(t * 1e9)) + 1_000_000_000
            hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                           frame_id="map")
            qx, qy, qz, qw = yaw_to_quaternion(yaw)
            odom = T[ODOMETRY_TYPE](
                header=hdr, child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),  # a particle filter's: no twist
                    angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)))
            for c in conns.values():
                w.write(c, ns, ts.serialize_cdr(odom, ODOMETRY_TYPE))
            if drive is not None:
                cmd = T[DRIVE_TYPE](header=hdr, drive=T["ackermann_msgs/msg/AckermannDrive"](
                    steering_angle=0.0, steering_angle_velocity=0.0, speed=2.0, acceleration=0.0, jerk=0.0))
                w.write(drive, ns + 5_000_000, ts.serialize_cdr(cmd, DRIVE_TYPE))
    return path


def _supervisor(track, kernel):
    return _core.Supervisor(kernel, track.centerline)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_cars_rosbag2_is_checked_from_rebuilt_states(tmp_path, track, kernel, storage):
    bag = _write_rosbag2(tmp_path / "car", track, storage)
    result = check_bag(bag, _supervisor(track, kernel), kernel)
    s = result.summary()
    assert s["method"] == "reconstructed"
    assert s["topics"]["pose"] == "/pf/pose/odom" and s["topics"]["drive"] == "/drive" and s["topics"]["scan"] == ""
    assert s["commands"] == 60 and s["skipped_before_pose"] == 0
    assert s["accepted"] + s["interventions"] == 60
    assert all(math.isfinite(c.state[3]) for c in result.commands)  # speed from pose differences
    assert result.commands[-1].state[3] == pytest.approx(2.0, rel=0.05)


def test_a_ros1_bag_with_other_topic_names_is_picked_by_type(tmp_path, track, kernel):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    for name in ("ackermann_msgs/msg/AckermannDrive", DRIVE_TYPE):
        ts.register(get_types_from_msg(SUPSAFE_DEFINITIONS[name], name))
    T = ts.types
    path = tmp_path / "car.bag"
    with Writer(path) as w:
        odom_c = w.add_connection("/car/odom", ODOMETRY_TYPE, typestore=ts)
        drive_c = w.add_connection("/vesc/high_level/ackermann_cmd", DRIVE_TYPE, typestore=ts)
        for k, (t, x, y, yaw) in enumerate(_drive_along(track, n=20)):
            ns = int(round(t * 1e9)) + 10**9
            hdr = T["std_msgs/msg/Header"](seq=k, stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9,
                                                                                          nanosec=ns % 10**9),
                                           frame_id="map")
            qx, qy, qz, qw = yaw_to_quaternion(yaw)
            vec = T["geometry_msgs/msg/Vector3"]
            odom = T[ODOMETRY_TYPE](header=hdr, child_frame_id="base_link",
                                    pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)),
                covariance=np.zeros(36)), twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(x=2.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)))
            w.write(odom_c, ns, ts.serialize_ros1(odom, ODOMETRY_TYPE))
            cmd = T[DRIVE_TYPE](header=hdr, drive=T["ackermann_msgs/msg/AckermannDrive"](
                steering_angle=0.4 if k == 10 else 0.0, steering_angle_velocity=0.0, speed=2.0, acceleration=0.0,
                jerk=0.0))
            w.write(drive_c, ns + 1000, ts.serialize_ros1(cmd, DRIVE_TYPE))
    s = check_bag(path, _supervisor(track, kernel), kernel).summary()
    assert s["topics"]["pose"] == "/car/odom" and s["topics"]["drive"] == "/vesc/high_level/ackermann_cmd"
    assert s["commands"] == 20


def _one_line_error(capsys, *argv):
    from supsafe.cli.main import main

    rc = main(["bag", "check", *argv, "--map", "lab17", "--kernel-profile", "paper"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    return [line for line in err if not line.startswith("kernel:")]


def test_a_bag_without_drive_commands_is_a_one_line_error(tmp_path, track, kernel, capsys, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    bag = _write_rosbag2(tmp_path / "nodrive", track, drive_topic=None)
    with pytest.raises(SupsafeError, match="no ackermann_msgs/msg/AckermannDriveStamped topic for the drive"):
        check_bag(bag, _supervisor(track, kernel), kernel)
    (err,) = _one_line_error(capsys, str(bag))
    assert "no ackermann_msgs/msg/AckermannDriveStamped topic" in err and "/pf/pose/odom" in err


def test_several_pose_topics_without_a_preferred_name_need_a_choice(tmp_path, track, kernel):
    bag = _write_rosbag2(tmp_path / "two", track, odom_topics=("/a/odom", "/b/odom"))
    with pytest.raises(SupsafeError, match="several nav_msgs/msg/Odometry topics .* --pose-topic"):
        check_bag(bag, _supervisor(track, kernel), kernel)
    s = check_bag(bag, _supervisor(track, kernel), kernel, pose_topic="/b/odom").summary()
    assert s["topics"]["pose"] == "/b/odom"
    with pytest.raises(SupsafeError, match="topic /drive is ackermann"):
        check_bag(bag, _supervisor(track, kernel), kernel, pose_topic="/drive")


def test_malformed_and_missing_bags_are_one_line_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\nnot really")
    (err,) = _one_line_error(capsys, str(tmp_path / "junk.mcap"))
    assert "not a readable bag" in err
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 5}\n")
    (err,) = _one_line_error(capsys, str(tmp_path / "dir"))
    assert "not a readable bag" in err
    (err,) = _one_line_error(capsys, str(tmp_path / "nothing"))
    assert "no such bag" in err
    (tmp_path / "notes.txt").write_text("hello")
    (err,) = _one_line_error(capsys, str(tmp_path / "notes.txt"))
    assert "not a bag" in err


def test_an_online_run_recorded_at_the_bridge_is_replayed_exactly(tmp_path, track, kernel):
    from supsafe.logs.bag_reader import read_decisions
    from supsafe.logs.online_recorder import RecordingBridge
    from supsafe.online.bridge import MessageBridge
    from supsafe.online.config import OnlineConfig
    from supsafe.online.driver import RealtimeDriver, SimulatedClock
    from supsafe.online.trainer import OnlineTrainer
    from supsafe.rl.td3 import TD3, TD3Config
    from supsafe.sim.reality import RealityEnv, RealityProfile

    pytest.importorskip("torch")
    clock = SimulatedClock()
    env = RealityEnv(track_map=track, profile=RealityProfile.nominal(), time_limit=None)
    env.reset(seed=0, options={"speed": 2.0})
    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=0))
    trainer = OnlineTrainer(agent, _supervisor(track, kernel), track.centerline, OnlineConfig(updates_per_tick=1),
                            clock=clock)
    bridge = RecordingBridge(MessageBridge(trainer), tmp_path / "online")
    RealtimeDriver(env, bridge, mode="interleaved").run(max_ticks=60)
    bridge.close()
    decisions = read_decisions(tmp_path / "online")
    assert len(decisions) == trainer.steps > 0
    assert sum(d["intervened"] for d in decisions) == trainer.interventions
    s = check_bag(tmp_path / "online", _supervisor(track, kernel), kernel).summary()
    assert s["counts"]["scan"] == s["counts"]["pose"] == s["counts"]["drive"] == 60
    assert s["status_matches"] == s["commands"] == trainer.steps
    assert s["interventions"] == trainer.interventions
    json.dumps(s)  # the --json line
