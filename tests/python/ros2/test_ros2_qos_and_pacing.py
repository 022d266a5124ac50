"""The node's QoS (which publishers its subscriptions hear, what the F1Tenth stack uses) and its
drive pacing (the ackermann mux's 0.2 s timeout is never at risk from one late message)."""

from __future__ import annotations

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.ros2.node import DEFAULTS, build_session
from supsafe.ros2.pacing import MIN_MESSAGES_PER_TIMEOUT, MUX_TIMEOUT_S, DrivePacer
from supsafe.ros2.qos import ACKERMANN_MUX_DRIVE, PARTICLE_FILTER_POSE, QOS_PROFILES, QosSpec, qos_profile, receives

RELIABLE, BEST_EFFORT = QosSpec("reliable", 10), QosSpec("best_effort", 10)


def test_a_reliable_subscriber_never_hears_a_best_effort_publisher():
    assert not receives(publisher=BEST_EFFORT, subscriber=RELIABLE)
    assert receives(RELIABLE, RELIABLE) and receives(RELIABLE, BEST_EFFORT) and receives(BEST_EFFORT, BEST_EFFORT)


def test_the_defaults_hear_the_f1tenth_stack_and_reach_its_mux():
    scan, odom, drive = (qos_profile(DEFAULTS[k]) for k in ("scan_qos", "odom_qos", "drive_qos"))
    assert DEFAULTS["scan_qos"] == "sensor_data" and scan.reliability == "best_effort"
    assert receives(QOS_PROFILES["sensor_data"], scan) and receives(RELIABLE, scan)  # any LiDAR driver
    assert PARTICLE_FILTER_POSE.reliability == "reliable" and receives(PARTICLE_FILTER_POSE, odom)
    assert receives(drive, ACKERMANN_MUX_DRIVE)
    assert not receives(qos_profile("best_effort"), ACKERMANN_MUX_DRIVE)  # drive_qos:=best_effort: the mux hears none


def test_bad_qos_and_rates_are_refused_before_anything_is_built():
    for bad, match in (({"scan_qos": "fast"}, "scan_qos must be one of sensor_data, reliable, best_effort"),
                       ({"drive_rate_hz": 10.0}, "fewer than 4 in the mux's 0.2 s timeout"),
                       ({"rate_hz": 4.0}, "less than two ticks"),
                       ({"tick_on": "lidar"}, "tick_on must be one of timer, scan")):
        with pytest.raises(SupsafeError, match=match):
            build_session("train", {"map": "no-such-map", **bad})
    with pytest.raises(SupsafeError, match="depth"):
        QosSpec("reliable", 0)


def _drive(pacer: DrivePacer, *, until: float, tick_times, step: float = 0.001) -> list:
    """The times the node sends a drive message when it ticks at ``tick_times`` and checks for a
    repeat every ``step`` (a loop that never sleeps too long)."""
    sent, ticks = [], list(tick_times)
    for now in np.arange(0.0, until, step):
        if ticks and now >= ticks[0] - 1e-12:
            ticks.pop(0)
            pacer.ticked(now, "cmd")
            sent.append(now)
        elif pacer.repeat(now) is not None:
            sent.append(now)
    return sent


def test_the_default_rates_keep_four_messages_inside_every_mux_timeout():
    pacer = DrivePacer(DEFAULTS["rate_hz"], DEFAULTS["drive_rate_hz"], DEFAULTS["mux_timeout_s"])
    assert pacer.drive_period_s * MIN_MESSAGES_PER_TIMEOUT <= MUX_TIMEOUT_S + 1e-12
    sent = np.array(_drive(pacer, until=2.0, tick_times=np.arange(0.0, 2.0, 0.1)))
    assert np.diff(sent).max() <= pacer.drive_period_s + 0.0015
    assert len(sent) == pytest.approx(40, abs=1)
    # ticks 60 ms late now and then: the repeats still cover the gap
    late = [t + (0.06 if k % 5 == 4 else 0.0) for k, t in enumerate(np.arange(0.0, 2.0, 0.1))]
    assert np.diff(_drive(DrivePacer(10.0, 20.0), until=2.0, tick_times=late)).max() <= 0.0515


def test_repeats_stop_when_the_ticks_stop():
    pacer = DrivePacer(10.0, 20.0)
    sent = _drive(pacer, until=1.0, tick_times=[0.0, 0.1, 0.2])
    assert max(sent) <= 0.2 + pacer.hold_s + 1e-9  # the mux then times out, as it should
    assert pacer.repeat(0.9) is None


def test_scan_ticks_follow_a_40_hz_lidar_at_10_hz_and_fall_back_to_the_timer():
    pacer = DrivePacer(10.0, 20.0, tick_on="scan")
    ticks = []
    for now in np.arange(0.0, 2.0, 0.025):  # a scan every 25 ms
        if pacer.tick_on_scan(now):
            pacer.ticked(now, "cmd")
            ticks.append(now)
    assert np.allclose(np.diff(ticks), 0.1)
    assert not pacer.timer_tick_due(ticks[-1] + 0.14) and pacer.timer_tick_due(ticks[-1] + 0.15)
    assert pacer.next_event(ticks[-1]) == pytest.approx(ticks[-1] + 0.05)  # the first repeat


def test_a_timer_tick_more_than_a_period_late_restarts_the_schedule():
    pacer = DrivePacer(10.0, 40.0)
    assert pacer.timer_tick_due(0.0)
    pacer.ticked(0.0, "cmd")
    assert not pacer.timer_tick_due(0.09) and pacer.timer_tick_due(0.1)
    pacer.ticked(0.35, "cmd")  # a stall: no burst of catch-up ticks after it
    assert pacer.next_tick == pytest.approx(0.45)
