"""An environment whose agent chooses its speed (``max_speed``): the documented action mapping, the speed in
the observation, and the constant-speed default unchanged."""

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.env_options import EnvOptions, action_of_speed, speed_of_action


def test_default_env_is_constant_speed_and_steering_only():
    env = F1TenthEnv("lab17")
    assert env.action_space.shape == (1,)
    assert env.observation_space.shape == (20,)
    assert env.max_speed is None


def test_speed_entry_maps_minus_one_to_stop_and_plus_one_to_max_speed():
    rng = (0.0, 6.0)
    assert speed_of_action(-1.0, rng) == 0.0
    assert speed_of_action(0.0, rng) == 3.0
    assert speed_of_action(1.0, rng) == 6.0
    assert speed_of_action(7.0, rng) == 6.0 and speed_of_action(-3.0, rng) == 0.0  # clipped like the action space
    assert np.isnan(speed_of_action(float("nan"), rng))
    for v in (0.0, 1.3, 6.0):
        assert speed_of_action(action_of_speed(v, rng), rng) == pytest.approx(v)


def test_max_speed_env_acts_in_steer_and_speed_and_observes_its_speed():
    env = F1TenthEnv("lab17", max_speed=4.0, time_limit=None)
    assert env.action_space.shape == (2,)
    assert env.observation_space.shape == (21,)
    assert env.speed_range == (0.0, 4.0)
    obs, info = env.reset(seed=0, options={"speed": 2.0})
    assert obs.shape == (21,) and obs[-1] == pytest.approx(0.5)
    for _ in range(15):  # -1: brake to a stop
        obs, _, terminated, _, info = env.step(np.array([0.0, -1.0], dtype=np.float32))
        assert not terminated
    assert info["speed"] < 0.05 and obs[-1] == pytest.approx(info["speed"] / 4.0, abs=1e-6)
    assert env.observation_space.contains(obs)
    speeds = []
    for _ in range(10):  # 0: half of max_speed
        obs, _, _, _, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
        speeds.append(info["speed"])
    assert speeds[-1] == pytest.approx(2.0, abs=0.05)
    assert obs[-1] == pytest.approx(speeds[-1] / 4.0, abs=1e-6)


def test_max_speed_is_checked_and_owns_the_speed_range():
    with pytest.raises(SupsafeError, match="max_speed"):
        EnvOptions(max_speed=0.0)
    with pytest.raises(SupsafeError, match="speed_range"):
        EnvOptions(max_speed=3.0, speed_range=(1.0, 2.0))


def test_older_speed_action_keeps_its_range_and_observation():
    env = F1TenthEnv("lab17", speed_action=True)
    assert env.action_space.shape == (2,) and env.observation_space.shape == (20,)
    assert env.speed_range == (0.5, 4.0)
