"""The speed-choosing supervised reward (SupervisedProgressReward): -1 alone at an intervention; else the
progress term, per lap or per metre, minus the step cost. Over a scripted environment (no simulator)."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.progress_reward import SupervisedProgressReward
from supsafe.rl.td3 import TD3Config
from supsafe.rl.train_config import TrainConfig

LENGTH = 20.0  # the scripted track's centerline [m]


class _Scripted(gym.Env):
    """Steps along ``moves`` (metres of progress, or "X" for an intervention that moves nothing), reward as a
    SupervisorWrapper gives it (-1 at an intervention, else 0)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, moves) -> None:
        self.track_map = SimpleNamespace(centerline=SimpleNamespace(length=LENGTH))
        self.moves, self.k, self.progress = list(moves), 0, 5.0

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, np.float32), {"progress": self.progress}

    def step(self, action):
        move = self.moves[self.k]
        self.k += 1
        intervened = move == "X"
        self.progress += 0.0 if intervened else float(move)
        info = {"progress": self.progress, "intervened": intervened, "collision": False}
        return np.zeros(1, np.float32), -1.0 if intervened else 0.0, intervened, False, info


def _rewards(env, n):
    env.reset(seed=0)
    return [env.step(np.zeros(1, np.float32))[1] for _ in range(n)]


def test_per_lap_is_the_baselines_term():
    env = SupervisedProgressReward(_Scripted([0.2, 0.0, "X", 0.1]), 1.0)
    assert _rewards(env, 4) == pytest.approx([0.2 / LENGTH, 0.0, -1.0, 0.1 / LENGTH])


def test_per_metre_pays_the_same_per_metre_on_any_track():
    env = SupervisedProgressReward(_Scripted([0.2, 0.0, "X", 0.1]), 0.5, unit="metre")
    assert _rewards(env, 4) == pytest.approx([0.1, 0.0, -1.0, 0.05])


def test_the_step_cost_makes_standing_cost_and_keeps_the_intervention_alone():
    env = SupervisedProgressReward(_Scripted([0.2, 0.0, "X"]), 1.0, unit="metre", step_cost=0.01)
    assert _rewards(env, 3) == pytest.approx([0.19, -0.01, -1.0])
    env = SupervisedProgressReward(_Scripted([0.2, 0.0]), 0.0, step_cost=0.01)  # a time term alone
    assert _rewards(env, 2) == pytest.approx([-0.01, -0.01])


@pytest.mark.parametrize("kwargs, message", [
    ({"weight": 0.0}, "positive weight or step_cost"),
    ({"weight": -1.0}, "non-negative weight"),
    ({"weight": 1.0, "step_cost": float("nan")}, "non-negative step_cost"),
    ({"weight": 1.0, "unit": "mile"}, "unknown progress unit"),
])
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(SupsafeError, match=message):
        SupervisedProgressReward(_Scripted([]), **kwargs)


def test_train_config_keeps_the_papers_reward_by_default():
    config = TrainConfig()
    assert (config.progress_reward, config.progress_reward_unit, config.step_cost) == (0.0, "lap", 0.0)
    TrainConfig(progress_reward=1.0, progress_reward_unit="metre", step_cost=0.001, td3=TD3Config()).validate()
    with pytest.raises(SupsafeError, match="step_cost is the supervised method's"):
        TrainConfig(method="baseline", step_cost=0.01, td3=TD3Config()).validate()
    with pytest.raises(SupsafeError, match="step_cost must be a non-negative number"):
        TrainConfig(step_cost=-0.1, td3=TD3Config()).validate()
    with pytest.raises(SupsafeError, match="unknown progress_reward_unit"):
        TrainConfig(progress_reward=1.0, progress_reward_unit="mile", td3=TD3Config()).validate()


def test_training_wraps_the_supervised_env_with_the_configured_reward():
    pytest.importorskip("supsafe.sim.env")
    from supsafe.rl.training import make_training_env
    from supsafe.safety.supervisor import make_supervisor
    from supsafe.track.maps import load_map

    track = load_map("lab17", require_centerline=True)
    supervisor = make_supervisor(track, profile="paper")
    config = TrainConfig(map="lab17", kernel_profile="paper", progress_reward=0.5, progress_reward_unit="metre",
                         step_cost=0.002, td3=TD3Config()).validate()
    env, _ = make_training_env(config, track, supervisor=supervisor)
    assert isinstance(env, SupervisedProgressReward)
    assert (env.weight, env.unit, env.step_cost) == (0.5, "metre", 0.002)
    plain, _ = make_training_env(TrainConfig(map="lab17", kernel_profile="paper", td3=TD3Config()), track,
                                 supervisor=supervisor)
    assert not isinstance(plain, SupervisedProgressReward)  # the paper's reward
