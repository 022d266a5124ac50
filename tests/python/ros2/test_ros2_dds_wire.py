"""The node's bridge over DDS with ROS 2's conventions (``rt/`` topics, ``::msg::dds_::`` type names,
classic CDR), and the wire test: a simulated car and the supervised trainer in two processes on
the loopback interface."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.online import messages as C

pytest.importorskip("cyclonedds.domain")

from supsafe.ros2.dds import idl  # noqa: E402 - only with cyclonedds
from supsafe.ros2.dds.transport import dds_topic_name  # noqa: E402
from supsafe.ros2.dds.wiretest import run_wiretest, wiretest_report  # noqa: E402


def test_topics_and_types_have_ros2_names():
    assert dds_topic_name("/scan") == "rt/scan" and dds_topic_name("/pf/pose/odom") == "rt/pf/pose/odom"
    for bad in ("scan", "/", "/a//b", "/a/"):
        with pytest.raises(SupsafeError, match="absolute"):
            dds_topic_name(bad)
    assert idl.LaserScan.__idl_typename__ == "sensor_msgs::msg::dds_::LaserScan_"
    assert idl.Odometry.__idl_typename__ == "nav_msgs::msg::dds_::Odometry_"
    assert idl.AckermannDriveStamped.__idl_typename__ == "ackermann_msgs::msg::dds_::AckermannDriveStamped_"
    assert idl.Header.__idl_typename__ == "std_msgs::msg::dds_::Header_"
    assert idl.Time.__idl_typename__ == "builtin_interfaces::msg::dds_::Time_"


def _cdr_string(s: str, offset: int) -> tuple:
    raw = s.encode() + b"\0"
    pad = (-offset) % 4
    return b"\0" * pad + struct.pack("<I", len(raw)) + raw, offset + pad + 4 + len(raw)


def test_a_drive_message_is_the_cdr_ros2_puts_on_the_wire():
    # classic little-endian CDR (encapsulation 0x0001), alignment counted after the 4-byte header
    msg = C.make_drive(0.25, 2.0, 12.5, frame_id="base_link", msg_type=idl.AckermannDriveStamped)
    body = struct.pack("<iI", 12, 500_000_000)
    frame, offset = _cdr_string("base_link", len(body))
    body += frame + b"\0" * ((-offset) % 4) + struct.pack("<5f", 0.25, 0.0, 2.0, 0.0, 0.0)
    assert msg.serialize() == b"\x00\x01\x00\x00" + body


def test_dds_messages_go_through_the_bridges_conversions_unchanged():
    scan = C.make_laser_scan(np.linspace(1.0, 5.0, 1080), -2.35, 4.7 / 1079, 0.0, 30.0, 3.25, msg_type=idl.LaserScan)
    back = idl.LaserScan.deserialize(scan.serialize())
    assert np.array_equal(C.scan_to_observation(back)[0], C.scan_to_observation(scan)[0])
    odom = C.make_odometry(1.0, 2.0, 0.5, 4.0, vx=2.0, msg_type=idl.Odometry)
    pose = C.odometry_to_pose(idl.Odometry.deserialize(odom.serialize()))
    assert (pose["x"], pose["y"], pose["speed"], pose["stamp"]) == (1.0, 2.0, 2.0, 4.0)
    assert pose["yaw"] == pytest.approx(0.5)


def test_the_report_joins_ticks_and_receipts_and_checks_the_commands():
    ns = 1_000_000_000
    start = 100.0
    ticks = [(int((start + 0.1 * k) * ns), int((start + 0.1 * k - 0.004) * ns), 0.1, 2.0, k == 5, False, 0.001)
             for k in range(1, 30)]
    receipts = [(t[0] / ns + 0.002, t[0], 0.1, 2.0) for t in ticks if t != ticks[7]]  # one tick's message lost
    receipts += [(t[0] / ns + 0.052, t[0], 0.1, 2.0) for t in ticks if t != ticks[7]]  # the repeats
    receipts.append((start + 2.05, ticks[-1][0], 0.6, 2.0))  # beyond the servo
    r = wiretest_report(ticks, receipts, car_start=start, car_end=start + 3.1, warmup_s=0.5, speed=2.0,
                        steer_limits=(-0.4189, 0.4189))
    assert r["ticks"] == 25 and r["ticks_lost"] == 1 and r["missed_deadlines"] == 1
    assert r["scan_to_drive_p50_ms"] == pytest.approx(6.0, abs=1e-3)
    assert r["tick_to_drive_p99_ms"] == pytest.approx(2.0, abs=1e-3)
    assert r["commands_out_of_limits"] == 1 and not r["targets_met"]
    # the lost tick leaves 150 ms between its neighbours' messages: inside the mux's 0.2 s
    assert r["drive_gap_max_ms"] == pytest.approx(150.0, abs=0.01) and r["drive_gaps_over_mux_timeout"] == 0


@pytest.mark.slow
def test_a_simulated_car_and_the_trainer_talk_ros2_over_dds_on_loopback(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    r = run_wiretest(6.0, warmup_s=1.0, node_params={"updates_per_tick": 2})
    assert r["ticks"] >= 45 and r["ticks_lost"] == 0, r  # 10 Hz for 6 s, every command arrived
    assert r["commands_out_of_limits"] == 0 and not r["collided"] and r["progress_m"] > 3.0, r
    assert r["scans_taken"] >= 0.9 * r["scans_published"] > 0 and r["poses_taken"] > 0, r
    assert r["rejected_scans"] == r["rejected_poses"] == 0, r["last_rejection"]
    assert r["repeats_sent"] > 0 and r["drive_messages_received"] > r["ticks"]
    assert math.isfinite(r["scan_to_drive_p50_ms"]) and r["scan_to_drive_p50_ms"] < 100.0, r  # a loaded CI machine
    assert r["updates"] > 0  # the trainer trained
