"""first_safe_pose / has_safe_action on the fake corridor's supervisor (the real kernel's case is
tests/python/sim/test_supervised_start.py)."""

import math

import pytest

from supsafe.safety.safe_start import START_SEARCH_STEP, first_safe_pose, has_safe_action, stopped_for_good
from train_fakes import LAP_LENGTH, FakeCorridorEnv, UnsafeBefore


def test_the_first_pose_with_a_safe_action_from_an_arc_length_on():
    line = FakeCorridorEnv().track_map.centerline
    sup = UnsafeBefore(1.0)
    assert not has_safe_action(sup, (0.5, 0.0, 0.0), 2.0) and has_safe_action(sup, (1.0, 0.0, 0.0), 2.0)
    shift, pose = first_safe_pose(sup, line, 0.2, 2.0)
    assert shift == pytest.approx(0.8) and pose == pytest.approx((1.0, 0.0, 0.0))
    assert first_safe_pose(sup, line, 3.0, 2.0) == (0.0, pytest.approx((3.0, 0.0, 0.0)))  # already safe

    class SafeFromOneToFive(UnsafeBefore):
        def supervise(self, state, steer, speed):
            return super().supervise([state[0] if state[0] <= 5.0 else -1.0, *state[1:]], steer, speed)

    # it goes round the lap: from 0.6 m before the end, past the end to x = 1
    shift, pose = first_safe_pose(SafeFromOneToFive(1.0), line, LAP_LENGTH - 0.6, 2.0)
    assert shift == pytest.approx(1.6) and pose[0] == pytest.approx(1.0)
    assert first_safe_pose(UnsafeBefore(math.inf), line, 0.0, 2.0, step=10 * START_SEARCH_STEP) is None


def test_stopped_for_good_only_without_a_safe_action_standing_and_without_speed_modes():
    assert stopped_for_good("no_safe_action", False, 0.0)
    assert not stopped_for_good("no_safe_action", False, 0.5)  # still braking
    assert not stopped_for_good("no_safe_action", True, 0.0)  # a speed kernel moves off by itself
    assert not stopped_for_good("intervened", False, 0.0) and not stopped_for_good("invalid_input", False, 0.0)
