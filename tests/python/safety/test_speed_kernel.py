"""The steering × speed kernel (KernelParams.speeds >= 2): modes, bins, the fast build against the
numpy reference, standstill and move-off, the audit, and the supervisor with the agent's speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_kernel import kernel_array, reference_kernel

from supsafe import _core
from supsafe.errors import SupsafeError
from supsafe.safety.kernel import build_kernel, kernel_params, load_kernel

RES = 0.05


def _open_square(side: float = 4.0) -> _core.OccupancyGrid:
    n = round(side / RES)
    free = np.ones((n, n), bool)
    free[:2, :] = free[-2:, :] = False
    free[:, :2] = free[:, -2:] = False
    return _core.OccupancyGrid(free, RES, (0.0, 0.0, 0.0))


# Coarse enough for the numpy reference: 3 speed levels up to 1.5 m/s, 3 steering levels. At this
# resolution only the kernel that parks (live=0) keeps moving states; the live one collapses, and the
# equality then covers every sweep of the collapse.
COARSE = dict(cells_per_metre=10, headings=16, modes=3, heading_splits=1, intermediate_points=2, speeds=3, speed=1.5)


def test_modes_bins_and_friction_limit():
    p = kernel_params("robust", speeds=4, speed=6.0, modes=9)
    assert p.mode_count == 5 * 9
    assert p.speed_bins == 5 and p.actuator_bins == 45
    assert [p.speed_level(k) for k in range(5)] == [0.0, 1.5, 3.0, 4.5, 6.0]
    # Stop, then the bin's level shifted by -1, 0, +1, +2 (clamped to the levels).
    assert [p.mode_speed(a * 9, 2) for a in range(5)] == [0.0, 1.5, 3.0, 4.5, 6.0]
    assert [p.mode_speed(a * 9, 0) for a in range(5)] == [0.0, 0.0, 0.0, 1.5, 3.0]
    assert p.mode_steer(0) == pytest.approx(-0.4) and p.mode_steer(9 + 4) == pytest.approx(0.0)
    # Bins: stopped [0, stop_speed], then halfway between levels, the top edge at the top speed.
    assert p.speed_bin(0.0) == 0 and p.speed_bin(0.04) == 0 and p.speed_bin(0.06) == 1
    assert p.speed_bin(2.2) == 1 and p.speed_bin(2.3) == 2 and p.speed_bin(6.0) == 4
    assert p.speed_bin(6.01) == -1 and p.speed_bin(-0.1) == -1 and p.speed_bin(math.nan) == -1
    # v² tan δ / L <= μ g: the steering allowed shrinks with speed, and with the friction.
    wheelbase = p.vehicle.lf + p.vehicle.lr
    assert p.max_steer_at(6.0) == pytest.approx(math.atan(wheelbase * p.vehicle.mu * 9.81 / 36.0))
    assert p.max_steer_at(1.0) == pytest.approx(0.4)
    slippery = kernel_params("robust", speeds=4, speed=6.0, vehicle=_core.VehicleParams(mu=0.35))
    assert slippery.max_steer_at(3.0) < p.max_steer_at(3.0)
    # A constant-speed kernel is the one-speed case: every speed maps to its one bin.
    c = kernel_params("robust")
    assert c.speeds == 1 and c.speed_bins == 1 and c.mode_count == c.modes and c.speed_bin(0.3) == 0


def test_bad_speed_params_name_the_field():
    with pytest.raises(SupsafeError, match="stop_speed"):
        kernel_params("robust", speeds=3, speed=1.5, stop_speed=0.5).validate()
    with pytest.raises(SupsafeError, match="modes"):
        kernel_params("robust", speeds=3, speed=1.5, modes=13).validate()
    with pytest.raises(SupsafeError, match="speeds"):
        kernel_params("paper", speeds=3).validate()


@pytest.mark.parametrize("live", [0, 1])
def test_fast_build_equals_reference_with_speed_modes(live):
    k = build_kernel(_open_square(), "robust", threads=2, live=live, **COARSE)
    table = k.successor_table()
    assert table["modes"] == 15 and table["steer_bins"] == k.actuator_bins == 12
    # The friction limit leaves some (bin, mode) pairs unusable only at higher speeds: none here.
    ref, sweeps = reference_kernel(k.drivable_array(), k.footprint_array(), table)
    fast = kernel_array(k)
    assert fast.shape == ref.shape == (k.nx, k.ny, k.headings, k.actuator_bins)
    assert np.array_equal(fast, ref), f"{np.sum(fast != ref)} states differ"
    assert 1 <= k.stats["iterations"] <= sweeps
    if not live:
        assert 0 < k.stats["safe_states"] < k.stats["drivable_states"]
    k1 = build_kernel(_open_square(), "robust", threads=1, live=live, **COARSE)
    assert np.array_equal(kernel_array(k1), fast)


def test_fast_build_equals_reference_with_more_than_32_modes():
    # 7 steering levels x 5 speed actions = 35 modes: the builder's memo then holds 64-bit mode sets
    # (the speed study's kernels are of this kind), and the sweeps keep memos only for the words
    # that survive an evaluation.
    k = build_kernel(_open_square(3.0), "robust", threads=2, live=0,
                     **dict(COARSE, modes=7, headings=12, speeds=2, speed=1.0))
    table = k.successor_table()
    assert table["modes"] == 35
    ref, _ = reference_kernel(k.drivable_array(), k.footprint_array(), table)
    fast = kernel_array(k)
    assert np.array_equal(fast, ref), f"{np.sum(fast != ref)} states differ"
    assert 0 < k.stats["safe_states"] < k.stats["drivable_states"]


def test_friction_makes_modes_unusable_and_the_reference_still_agrees():
    # Slippery floor, 2 m/s top: full steering at the top level exceeds the friction limit.
    params = dict(COARSE, speed=2.0, live=0, vehicle=_core.VehicleParams(mu=0.3))
    k = build_kernel(_open_square(), "robust", threads=2, **params)
    table = k.successor_table()
    assert 0 < table["usable"].sum() < table["usable"].size
    ref, _ = reference_kernel(k.drivable_array(), k.footprint_array(), table)
    assert np.array_equal(kernel_array(k), ref)


# 61 heading bins: with 31 (0.2 rad) the live kernel of this square comes out empty.
SQUARE = dict(cells_per_metre=20, headings=61, modes=5, speeds=3, speed=1.5)


@pytest.fixture(scope="module")
def square_kernel():
    """A live kernel (the default): a stopped state is kept only where the car can move off."""
    return build_kernel(_open_square(5.0), "robust", threads=2, **SQUARE)


@pytest.fixture(scope="module")
def parking_kernel():
    """live=0: braking to a standstill is safe for ever wherever the footprint is free."""
    return build_kernel(_open_square(5.0), "robust", threads=2, live=0, **SQUARE)


def _stopped(kernel):
    out = np.ones_like(kernel.drivable_array())
    for s in range(kernel.steer_bins):
        out &= kernel.safe_array(steer_bin=s, speed_bin=0)
    return out


def _moving(kernel, b):
    out = np.zeros_like(kernel.drivable_array())
    for s in range(kernel.steer_bins):
        out |= kernel.safe_array(steer_bin=s, speed_bin=b)
    return out


def test_standstill_is_safe_wherever_the_footprint_is_when_not_live(parking_kernel):
    k = parking_kernel
    drivable = k.drivable_array()
    # A stopped car braking is safe for ever where its creep stays clear: nearly all of K⁰.
    assert _stopped(k).sum() >= 0.9 * drivable.sum()
    for b in range(1, k.speed_bins):
        assert 0 < _moving(k, b).sum() <= drivable.sum()


def test_a_live_kernel_keeps_only_stops_the_car_can_leave(square_kernel, parking_kernel):
    live, parking = square_kernel, parking_kernel
    assert live.params.live == 1 and parking.params.live == 0
    stopped_live, stopped_parking = _stopped(live), _stopped(parking)
    assert 0 < stopped_live.sum() < stopped_parking.sum()
    assert not (stopped_live & ~stopped_parking).any()  # live ⊆ not live
    # Stopped with the nose 30 cm from a wall (no reverse): safe to stay, impossible to leave.
    x, y, yaw = 4.9 - 0.29 - 0.3, 2.5, 0.0
    assert parking.is_safe(x, y, yaw, 0.0, 0.0) and not live.is_safe(x, y, yaw, 0.0, 0.0)
    # Stopped in the lower half facing +x, room to turn left: live. (At this resolution the
    # kernel keeps the states that can circle; the middle of the square, which must turn either
    # way within 2.5 m, is not among them.)
    assert live.is_safe(1.5, 1.0, 0.0, 0.0, 0.0)
    for b in range(1, live.speed_bins):
        assert _moving(live, b).sum() > 0


@pytest.mark.parametrize("which", ["square_kernel", "parking_kernel"])
def test_audit_finds_no_violation(which, request):
    r = request.getfixturevalue(which).audit(_open_square(5.0), samples=3000, threads=2)
    assert r["samples"] == 3000
    assert r["violations"] == 0, r["examples"]


def test_save_load_keeps_the_speed_modes(square_kernel, tmp_path):
    path = tmp_path / "speed.kernel"
    square_kernel.save(str(path))
    loaded = _core.ViabilityKernel.load(str(path), _open_square(5.0))
    assert loaded.params == square_kernel.params and loaded.params.speeds == 3
    assert np.array_equal(kernel_array(loaded), kernel_array(square_kernel))
    other = kernel_params("robust", **dict(SQUARE, speeds=4))
    with pytest.raises(SupsafeError, match="speeds"):
        load_kernel(path, _open_square(5.0), params=other)


def _supervisor(kernel):
    centre = 2.5
    pts = np.array([[centre + 1.2 * math.cos(t), centre + 1.2 * math.sin(t)] for t in np.linspace(0, 2 * math.pi, 80)])
    line = _core.Centerline(pts[:-1])
    return _core.Supervisor(kernel, line)


def _state(x, y, yaw, speed, steer=0.0):
    return np.array([x, y, steer, speed, yaw, 0.0, 0.0])


def test_supervisor_applies_the_agents_speed_and_clamps_beyond_the_top(square_kernel):
    sup = _supervisor(square_kernel)
    assert sup.speed_modes
    s = _state(2.5, 1.3, 0.0, 1.0)
    d = sup.supervise(s, 0.0, 1.0)
    assert d.status == _core.SupervisorStatus.SAFE and d.speed == 1.0
    sup.reset()
    d = sup.supervise(s, 0.0, 5.0)  # beyond the top speed: checked (and applied) as clamped
    assert d.status == _core.SupervisorStatus.INTERVENED and d.speed == pytest.approx(1.5)
    assert d.fallback == _core.Fallback.CLAMPED


def test_from_a_standstill_it_moves_off_again(square_kernel):
    sup = _supervisor(square_kernel)
    # Stopped in the lower half, facing along +x (a live stop): the agent asks to go.
    s = _state(1.5, 1.0, 0.0, 0.0)
    d = sup.supervise(s, 0.0, 1.0)
    assert d.status in (_core.SupervisorStatus.SAFE, _core.SupervisorStatus.INTERVENED)
    assert d.speed > 0.0
    # Stopped facing a wall at a few cm: it must not drive on, but braking stays certified.
    sup.reset()
    near = _state(4.5, 2.5, 0.0, 0.0)
    d = sup.supervise(near, 0.0, 1.5)
    assert d.status != _core.SupervisorStatus.SAFE


def test_an_agent_asking_to_move_is_stopped_only_when_no_vouched_moving_mode_passes(square_kernel):
    # The nearest mode to the agent's action that passes is applied, the modes the kernel vouches for
    # first and among them those that keep moving before those that brake to a stop: a substitute stop
    # means every moving mode the kernel vouches for at the state failed its check.
    sup = _supervisor(square_kernel)
    k = square_kernel
    rng = np.random.default_rng(3)
    stops = moving = 0
    for _ in range(3000):
        s = _state(rng.uniform(0.4, 4.6), rng.uniform(0.4, 4.6), rng.uniform(0, 2 * math.pi),
                   rng.uniform(0.3, 1.5), rng.uniform(-0.4, 0.4))
        sup.reset(s[2])
        ask_steer, ask_speed = rng.uniform(-0.4, 0.4), rng.uniform(0.3, 1.5)
        d = sup.supervise(s, ask_steer, ask_speed)
        if d.fallback != _core.Fallback.NEAREST_MODE:
            continue
        if d.speed > 0.0:
            moving += 1
            continue
        stops += 1
        vbin = k.speed_bin(s[3])
        vouched = k.safe_modes(s[0], s[1], s[4], s[2], s[3])
        for m in range(k.modes):
            speed = k.mode_speed(m, vbin)
            if speed > 0.0 and vouched >> m & 1:
                assert not sup.is_mode_safe(s, k.mode_steer(m), s[2], speed), (s, m)
    assert moving > 20 and stops > 0  # both kinds of substitute occur here
