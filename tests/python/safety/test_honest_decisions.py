"""Honest decisions: a changed action is an intervention, invalid input has its own status, the wrapper
refuses an action dimension it would drop, and the kernel commands exit non-zero on an empty kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supsafe import _core
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.safety.kernel import build_kernel, kernel_params
from supsafe.safety.supervised_action import FALLBACK_NAMES, STATUS_NAMES, supervise_action
from supsafe.safety.supervisor import make_supervisor
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.env_options import EnvOptions
from supsafe.sim.wrappers import SupervisorWrapper
from supsafe.track.generator import write_track
from supsafe.track.maps import load_map
from supsafe.track.narrow import narrow_loop


@pytest.fixture(scope="module")
def lab17(tmp_path_factory):
    track = load_map("lab17", require_centerline=True)
    kernel = build_kernel(track, params=kernel_params("robust"))
    return track, make_supervisor(track, kernel)


def start_state(track) -> np.ndarray:
    x, y, yaw = track.start_pose
    return np.array([x, y, 0.0, 2.0, yaw, 0.0, 0.0])


def test_every_status_and_fallback_has_a_name():
    assert set(STATUS_NAMES.values()) == {"safe", "intervened", "no_safe_action", "invalid_input"}
    assert "clamped" in FALLBACK_NAMES.values()


def test_a_clamped_or_changed_action_is_reported_as_changed(lab17):
    track, sup = lab17
    state = start_state(track)
    sup.reset(0.0)
    d = sup.supervise(state, 5.0, 3.0)  # the example: was SAFE with steer 0.4 / speed 2.0
    assert d.status != _core.SupervisorStatus.SAFE and d.intervened
    sup.reset(0.0)
    d = sup.supervise(state, 0.0, 3.0)  # only the speed changes
    assert d.status == _core.SupervisorStatus.INTERVENED and d.fallback == _core.Fallback.CLAMPED
    assert d.speed == pytest.approx(2.0) and d.steer == 0.0
    sup.reset(0.0)
    assert sup.supervise(state, 0.0, 2.0).status == _core.SupervisorStatus.SAFE


def test_invalid_input_has_its_own_status_and_stops(lab17):
    track, sup = lab17
    state = start_state(track)
    for steer, speed, bad_state in ((math.nan, 2.0, False), (0.0, math.inf, False), (0.0, 2.0, True)):
        s = state.copy()
        if bad_state:
            s[4] = math.nan
        d = sup.supervise(s, steer, speed)
        assert d.status == _core.SupervisorStatus.INVALID_INPUT and d.speed == 0.0 and d.intervened


def test_an_agent_that_only_steers_asks_for_the_kernels_speed(lab17):
    track, sup = lab17
    sup.reset(0.0)
    act = supervise_action(sup, start_state(track), np.array([0.0]), max_steer=0.4)
    assert act.status == "safe" and not act.intervened and act.speed == pytest.approx(sup.speed)
    sup.reset(0.0)
    act = supervise_action(sup, start_state(track), np.array([0.0]), max_steer=0.4, speed=3.0)
    assert act.intervened and act.fallback == "clamped"
    act = supervise_action(sup, start_state(track), np.array([np.nan]), max_steer=0.4)
    assert act.status == "invalid_input" and act.intervened and act.speed == 0.0


def test_the_wrapper_refuses_a_speed_action_it_would_drop(lab17):
    track, sup = lab17
    env = F1TenthEnv(track_map=track, options=EnvOptions(speed_action=True))
    with pytest.raises(SupsafeError, match="certifies one constant speed"):
        SupervisorWrapper(env, sup)


@pytest.fixture(scope="module")
def empty_map(tmp_path_factory):
    """A short 0.7 m loop: the robust kernel at 2 m/s is empty on it."""
    out = tmp_path_factory.mktemp("empty") / "narrow07"
    write_track(narrow_loop(0.7, 11.0, seed=0), out)
    return out.with_suffix(".yaml")


def test_kernel_build_of_an_empty_kernel_exits_non_zero_with_one_line(empty_map, tmp_path, capsys):
    out = tmp_path / "k.kernel"
    rc = main(["kernel", "build", str(empty_map), "-o", str(out), "--modes", "9", "--speed", "2.0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and not out.exists()
    assert err[-1].startswith("supsafe: error: the robust kernel of map 'narrow07' (9 modes at 2.0 m/s) is empty")
    assert "m wide" in err[-1] and "What would help" in err[-1] and "paper" not in err[-1]


def test_audit_refuses_to_call_an_empty_kernel_sound(empty_map, tmp_path, capsys):
    track = load_map(empty_map)
    kernel = build_kernel(track, params=kernel_params("robust"))
    assert kernel.empty
    path = tmp_path / "empty.kernel"
    kernel.save(str(path))
    rc = main(["kernel", "audit", str(path), "--map", str(empty_map), "--samples", "1000"])
    err = capsys.readouterr().err
    assert rc != 0 and "EMPTY" in err and "not a sound supervisor" in err


def test_make_supervisor_on_an_empty_kernel_says_where_not_paper(empty_map):
    track = load_map(empty_map, require_centerline=True)
    kernel = build_kernel(track, params=kernel_params("robust"))
    with pytest.raises(SupsafeError) as info:
        make_supervisor(track, kernel)
    assert "m wide" in str(info.value) and "paper" not in str(info.value)
