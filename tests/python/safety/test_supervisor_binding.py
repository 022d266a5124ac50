"""The supervisor through the binding: decisions, errors, and the latency benchmark's keys."""

import argparse
import math

import numpy as np
import pytest

from supsafe import _core
from supsafe.bench import supervisor as bench
from supsafe.track.maps import load_map


@pytest.fixture(scope="module")
def lab17():
    track = load_map("lab17")
    kernel = _core.ViabilityKernel.build(track.grid, _core.KernelParams.robust())
    return track, kernel


def start_state(track):
    x, y = track.centerline.point_at(0.0)
    return np.array([x, y, 0.0, 2.0, track.centerline.heading_at(0.0) % (2 * math.pi), 0.0, 0.0])


def test_safe_action_passes_and_unsafe_one_is_replaced(lab17):
    track, kernel = lab17
    sup = _core.Supervisor(kernel, track.centerline)
    s = start_state(track)
    d = sup.supervise(s, 0.0, 2.0)
    assert d.status == _core.SupervisorStatus.SAFE and not d.intervened
    assert d.steer == 0.0 and d.speed == sup.speed == 2.0
    # Sideways toward the wall at full lock: replaced by a checked fallback.
    s_wall = s.copy()
    heading = s[4]
    w = track.centerline_array[0, 2]  # right half-width at the start
    s_wall[0] += (w - 0.35) * math.sin(heading)
    s_wall[1] -= (w - 0.35) * math.cos(heading)
    sup.reset(0.0)
    d = sup.supervise(s_wall, -0.4, 2.0)
    assert d.status == _core.SupervisorStatus.INTERVENED
    assert d.fallback in (_core.Fallback.PURE_PURSUIT, _core.Fallback.NEAREST_MODE)
    assert not sup.is_action_safe(s_wall, -0.4, 0.0)


def test_nan_and_off_map_stop_without_raising(lab17):
    track, kernel = lab17
    sup = _core.Supervisor(kernel, track.centerline)
    s = start_state(track)
    d = sup.supervise(s, float("nan"), 2.0)
    # invalid input has its own status (issue 12); the car still stops
    assert d.status == _core.SupervisorStatus.INVALID_INPUT and d.fallback == _core.Fallback.STOP
    assert d.speed == 0.0 and math.isfinite(d.steer)
    off = s.copy()
    off[0] += 1000.0
    assert sup.supervise(off, 0.0, 2.0).status == _core.SupervisorStatus.NO_SAFE_ACTION


def test_bad_state_shape_is_a_clear_error(lab17):
    track, kernel = lab17
    sup = _core.Supervisor(kernel, track.centerline)
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        sup.supervise(np.zeros(6), 0.0, 2.0)
    with pytest.raises((ValueError, TypeError)):
        _core.Supervisor(None, track.centerline)


def test_params_match_the_kernel_profile():
    robust = _core.SupervisorParams.for_kernel(_core.KernelParams.robust())
    assert robust.horizon == pytest.approx(robust.period)
    assert robust.mode_horizon == pytest.approx(_core.KernelParams.robust().transition_time)
    assert robust.check_drivable_each_step
    paper = _core.SupervisorParams.for_kernel(_core.KernelParams.paper())
    assert paper.kernel_check_times == pytest.approx([0.25, 0.5])
    assert not paper.check_drivable_each_step


def test_bench_supervisor_reports_its_figures():
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(["--map", "lab17", "--calls", "2000", "--python-calls", "500"])
    figures = bench.run(args)
    for key in ("cpp_median_us", "cpp_p99_us", "cpp_max_us", "python_median_us"):
        assert figures[key] > 0
    assert figures["cpp_calls"] == 2000
    assert 0.0 <= figures["intervention_fraction"] <= 1.0
