"""Message <-> numpy conversions, the message bridge and the ROS 2 entry points — all without ROS
(duck-typed messages)."""

import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.online import messages as C


def test_stamps_round_trip():
    for t in (0.0, 1.5, 1234567.000000001, -0.25, 1e-9):
        st = C.seconds_to_stamp(t)
        assert 0 <= st.nanosec < 1_000_000_000
        assert C.stamp_to_seconds(st) == pytest.approx(t, abs=1e-9)
    st = C.seconds_to_stamp(-0.25)
    assert (st.sec, st.nanosec) == (-1, 750_000_000)  # ROS keeps nanosec positive
    with pytest.raises(SupsafeError):
        C.seconds_to_stamp(math.nan)
    with pytest.raises(SupsafeError, match="Time"):
        C.stamp_to_seconds(object())


def test_yaw_quaternion_round_trip():
    for yaw in np.linspace(-math.pi + 1e-6, math.pi, 17):
        q = C.yaw_to_quaternion(yaw)
        assert C.quaternion_to_yaw(*q) == pytest.approx(yaw, abs=1e-12)
        assert C.quaternion_to_yaw(*(2.0 * v for v in q)) == pytest.approx(yaw, abs=1e-12)  # any norm
    with pytest.raises(SupsafeError):
        C.quaternion_to_yaw(0.0, 0.0, 0.0, 0.0)


def test_odometry_round_trip():
    msg = C.make_odometry(1.5, -2.0, 0.7, 12.25, vx=1.9, vy=0.1, yaw_rate=0.4)
    p = C.odometry_to_pose(msg)
    assert (p["x"], p["y"], p["stamp"]) == (1.5, -2.0, 12.25)
    assert p["yaw"] == pytest.approx(0.7)
    assert p["speed"] == pytest.approx(math.hypot(1.9, 0.1))
    assert p["slip"] == pytest.approx(math.atan2(0.1, 1.9))
    assert p["yaw_rate"] == 0.4 and p["has_twist"]
    # a particle filter publishes no twist
    assert not C.odometry_to_pose(C.make_odometry(0.0, 0.0, 0.0, 1.0))["has_twist"]
    # reversing: the slip is relative to the direction of travel
    beta = 0.05
    r = C.odometry_to_pose(C.make_odometry(0, 0, 0, 0, vx=-1.0 * math.cos(beta), vy=-1.0 * math.sin(beta)))
    assert r["speed"] == pytest.approx(-1.0) and r["slip"] == pytest.approx(beta)
    bad = C.make_odometry(0.0, 0.0, 0.0, 1.0)
    bad.pose.pose.position.x = math.nan
    with pytest.raises(SupsafeError, match="non-finite"):
        C.odometry_to_pose(bad)
    with pytest.raises(SupsafeError, match="Odometry"):
        C.odometry_to_pose(SimpleNamespace(pose=None))


def test_drive_round_trip():
    msg = C.make_drive(-0.31, 2.0, 3.5, frame_id="ego")
    assert C.drive_to_command(msg) == (-0.31, 2.0, 3.5)
    assert msg.header.frame_id == "ego" and msg.drive.acceleration == 0.0
    with pytest.raises(SupsafeError, match="finite"):
        C.make_drive(math.inf, 2.0, 0.0)
    with pytest.raises(SupsafeError, match="AckermannDriveStamped"):
        C.drive_to_command(SimpleNamespace())


class FakeLaserScanType:
    """Stands in for sensor_msgs.msg.LaserScan (a class whose instances have the fields)."""

    def __init__(self):
        self.header = SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id="")


def test_laser_scan_round_trip_and_the_simulators_observation():
    from supsafe.sim.env import F1TenthEnv

    env = F1TenthEnv("lab17", time_limit=None)
    obs, _ = env.reset(options={"speed": 2.0})
    ranges = env.full_scan()
    n, fov = env.settings.num_beams, env.settings.fov
    msg = C.make_laser_scan(ranges, -fov / 2, fov / (n - 1), 0.0, 30.0, 7.5)
    assert msg.angle_max == pytest.approx(fov / 2)
    got, stamp = C.scan_to_observation(msg, beams=20, fov=fov, range_scale=10.0)
    assert stamp == 7.5 and got.dtype == np.float32
    # angle-based beam choice = the env's index-based one; values equal up to float32 storage
    np.testing.assert_array_equal(C.observation_indices(n, -fov / 2, fov / (n - 1), 20, fov), env.beam_indices)
    np.testing.assert_allclose(got, obs, atol=1e-6)
    # a real message class works the same (lists instead of arrays)
    msg2 = C.make_laser_scan(ranges, -fov / 2, fov / (n - 1), 0.0, 30.0, 7.5, msg_type=FakeLaserScanType)
    assert isinstance(msg2.ranges, list)
    np.testing.assert_array_equal(C.scan_to_observation(msg2, fov=fov)[0], got)
    # a 1081-beam Hokuyo over 270 degrees gives the same directions within half a beam
    h = C.observation_indices(1081, -2.356, 4.712 / 1080, 20, 4.7)
    angles = -2.356 + h * 4.712 / 1080
    assert np.all(np.abs(angles - np.linspace(-2.35, 2.35, 20)) <= 4.712 / 1080 / 2 + 1e-12)


def test_dropouts_are_filled_from_neighbours_or_read_as_nothing_seen():
    r = np.array([1.0, np.inf, 2.0, np.nan, 3.0, 0.01, 40.0, 5.0, np.inf, np.inf, np.inf, np.inf, np.inf])
    idx = np.array([1, 3, 5, 6, 10, 0])
    got = C.select_beams(r, idx, window=2, range_min=0.05, range_max=30.0)
    # 1: inf -> neighbour 0 (lower first); 3: nan -> 2; 5: below range_min -> 4; 6: above range_max -> 5
    # is invalid too, 7 valid; 10: the whole window lost -> range_max; 0: valid
    np.testing.assert_array_equal(got, [1.0, 2.0, 3.0, 5.0, 30.0, 1.0])
    assert np.all(C.select_beams(r, idx, window=0, range_min=0.05)[[1, 4]] == 30.0)
    obs = C.ranges_to_observation(r, idx, range_scale=10.0, window=2, range_min=0.05, range_max=30.0)
    np.testing.assert_array_equal(obs, np.array([0.1, 0.2, 0.3, 0.5, 1.0, 0.1], dtype=np.float32))
    with pytest.raises(SupsafeError, match="no ranges"):
        C.select_beams([], [0])
    with pytest.raises(SupsafeError, match="range_scale"):
        C.ranges_to_observation(r, idx, range_scale=0.0)
    bad = C.make_laser_scan(r, 0.0, 0.0, 0.0, 30.0, 0.0)
    with pytest.raises(SupsafeError, match="increment"):
        C.scan_to_observation(bad)
    with pytest.raises(SupsafeError, match="LaserScan"):
        C.scan_to_observation(SimpleNamespace(ranges=[1.0]))


def test_bridge_counts_bad_messages_and_the_watchdog_stops_the_car():
    from supsafe import _core
    from supsafe.online.bridge import MessageBridge
    from supsafe.online.car import make_trainer
    from supsafe.online.config import OnlineConfig
    from supsafe.rl.td3 import TD3, TD3Config
    from supsafe.safety.kernel import kernel_params
    from supsafe.track.maps import load_map

    track = load_map("lab17")
    kernel = _core.ViabilityKernel.build(track.grid, kernel_params("paper"))
    sup = _core.Supervisor(kernel, track.centerline)
    clock = lambda: 0.0  # noqa: E731
    tr = make_trainer(TD3(20, 1, TD3Config.car(learning_starts=0)), sup, track, OnlineConfig(), clock=clock)
    bridge = MessageBridge(tr)
    x, y, yaw = track.start_pose
    scan = C.make_laser_scan(np.full(1080, 2.0), -2.35, 4.7 / 1079, 0.0, 30.0, 10.0)
    assert bridge.on_scan(scan, 10.0)
    assert bridge.on_odom(C.make_odometry(x, y, yaw, 10.0, vx=2.0), 10.0)
    cmd, drive = bridge.tick(10.05)
    assert cmd.source in ("agent", "intervened") and drive.drive.speed == cmd.speed == 2.0
    assert C.drive_to_command(drive)[2] == pytest.approx(10.05)
    # garbage is counted, not raised into the ROS callback
    assert not bridge.on_scan(SimpleNamespace(), 10.1)
    odo = C.make_odometry(x, y, yaw, 10.1)
    odo.pose.pose.orientation.w = 0.0
    odo.pose.pose.orientation.z = 0.0
    assert not bridge.on_odom(odo, 10.1)
    assert bridge.counters()["rejected_scans"] == 1 and bridge.counters()["rejected_poses"] == 1
    cmd, drive = bridge.tick(10.3)  # the good data is now 0.3 s old
    assert cmd.source == "watchdog" and drive.drive.speed == 0.0
    # arrival stamps: the message's own stamp is ignored
    arrival = MessageBridge(tr, stamp_source="arrival")
    assert arrival.on_scan(scan, 20.0) and arrival.on_odom(C.make_odometry(x, y, yaw, 0.0, vx=2.0), 20.0)
    assert arrival.tick(20.05)[0].source != "watchdog"
    with pytest.raises(SupsafeError, match="stamp_source"):
        MessageBridge(tr, stamp_source="gps")


def test_supsafe_imports_without_rclpy_and_the_cli_says_so():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import supsafe, supsafe.ros2, supsafe.ros2.node, supsafe.online.messages, supsafe.ros2.bridge\n"
            "from supsafe.cli.main import main\n"
            "sys.exit(main(['ros2', 'train', '--map', 'lab17']))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "rclpy" in lines[0] and "ROS 2" in lines[0]


def test_node_session_builds_runs_and_saves_without_ros(tmp_path, monkeypatch):
    from supsafe.rl.checkpoint import load_checkpoint
    from supsafe.ros2.node import DEFAULTS, build_session
    from supsafe.track.maps import load_map

    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    t = [0.0]
    params = {"map": "lab17", "kernel_profile": "paper", "out_dir": str(tmp_path / "run"), "updates_per_tick": 2}
    s = build_session("train", params, clock=lambda: t[0])
    assert s.trainer.config.schedule == DEFAULTS["schedule"] and s.trainer.config.updates_per_tick == 2
    track = load_map("lab17")
    x, y, yaw = track.start_pose
    for k in range(30):
        now = 0.1 * k
        s.bridge.on_scan(C.make_laser_scan(np.full(1080, 1.2), -2.35, 4.7 / 1079, 0.0, 30.0, now), now)
        s.bridge.on_odom(C.make_odometry(x + 0.2 * k, y, yaw, now, vx=2.0), now)
        cmd, drive = s.bridge.tick(now)
        s.trainer.train_until(t[0] + 1.0)  # nothing moves on this clock: granted updates all run
        assert drive.drive.speed in (0.0, 2.0)
    s.save(final=True)
    run = tmp_path / "run"
    for name in ("checkpoint.pt", "ticks.csv", "steps.csv", "recording.csv", "summary.json"):
        assert (run / name).is_file(), name
    ck = load_checkpoint(run / "checkpoint.pt")
    assert len(ck.buffer) == 29 and ck.extra["ros_params"]["map"] == "lab17"
    # drive: the trained agent, no training, no buffer
    d = build_session("drive", {**params, "agent": str(run / "checkpoint.pt"), "out_dir": ""})
    assert not d.trainer.config.train and d.trainer.buffer is None and d.out_dir is None
    with pytest.raises(SupsafeError, match="drive needs an agent"):
        build_session("drive", {"map": "lab17", "kernel_profile": "paper"})
    with pytest.raises(SupsafeError, match="unknown node parameter"):
        build_session("train", {"mapp": "lab17"})
    with pytest.raises(SupsafeError, match="speed must be a number"):
        build_session("train", {"map": "lab17", "speed": "fast"})
    with pytest.raises(SupsafeError, match="role"):
        build_session("fly", {})
    # the loop's tuning comes from the parameters; bad values are refused before anything is built
    assert s.tuning.gc == "manual" and s.tuning.priority is None and not s.tuning.lock_memory
    tuned = build_session("drive", {**params, "agent": str(run / "checkpoint.pt"), "out_dir": "", "gc_mode": "auto",
                                    "realtime_priority": 40, "lock_memory": True}).tuning
    assert (tuned.gc, tuned.priority, tuned.lock_memory) == ("auto", 40, True)
    for bad, match in (({"trainer_mode": "fork"}, "trainer_mode"), ({"gc_mode": "never"}, "gc_mode"),
                       ({"realtime_priority": 100}, "realtime_priority"), ({"lock_memory": 1}, "lock_memory")):
        with pytest.raises(SupsafeError, match=match):
            build_session("train", {"map": "lab17", **bad})
