"""SupervisorWrapper and BaselineReward semantics (on a fake corridor env and fake supervisor), and
a smoke run with stable-baselines3's TD3 through the wrapper."""

import math

import gymnasium as gym
import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.sim.drive_command import DriveCommand
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.wrappers import (
    BaselineReward,
    SupervisorWrapper,
    pending_steer,
    reset_pose,
    restore_env,
    snapshot_env,
    step_command,
    track_length,
    true_state,
)
from supsafe.track.maps import load_map
from train_fakes import LAP_LENGTH, FakeCorridorEnv, FakeSupervisor, UnsafeBefore


def _drift_to_wall(env, steer=1.0, limit=200):
    """Step with a constant action until the supervisor intervenes; returns that step's result."""
    for _ in range(limit):
        out = env.step(np.array([steer], np.float32))
        if out[4]["intervened"]:
            return out
        assert out[1] == 0.0 and not out[2]
    raise AssertionError("the supervisor never intervened")


def test_safe_step_passes_the_agent_action_with_zero_reward():
    env = SupervisorWrapper(FakeCorridorEnv(), FakeSupervisor())
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.1], np.float32))
    assert reward == 0.0 and not terminated and not truncated
    assert info["intervened"] is False and info["supervisor_status"] == "safe" and info["fallback"] == "none"
    np.testing.assert_allclose(info["agent_action"], [0.1], rtol=1e-6)
    np.testing.assert_allclose(info["applied_action"], info["agent_action"], rtol=1e-6)
    assert env.unwrapped.steer == pytest.approx(0.04, rel=1e-6)


def test_intervention_is_terminal_with_reward_minus_one_and_applies_the_safe_action():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, FakeSupervisor())
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = _drift_to_wall(env)
    assert reward == -1.0 and terminated and not truncated
    assert info["intervened"] is True and info["supervisor_status"] == "intervened"
    assert info["fallback"] == "pure_pursuit"
    assert info["agent_action"][0] == pytest.approx(1.0)
    assert info["applied_action"][0] < 1.0  # the safe action, not the agent's
    assert base.steer == pytest.approx(info["applied_action"][0] * base.max_steer, rel=1e-6)
    assert env.interventions == 1


def test_reset_after_an_intervention_continues_from_the_current_state():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, FakeSupervisor())
    env.reset(seed=0)
    obs, *_ = _drift_to_wall(env)
    state_before, resets_before = base.vehicle_state(), base.resets
    obs2, info = env.reset()
    assert info.get("continued") is True
    assert base.resets == resets_before  # the car was not reset
    np.testing.assert_array_equal(base.vehicle_state(), state_before)
    np.testing.assert_array_equal(obs2, obs)
    # an explicit seed (or options) always resets the car
    env.reset(seed=1)
    assert base.resets == resets_before + 1 and base.x == 0.0


def test_no_safe_action_stops_the_car_and_is_counted():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, FakeSupervisor())
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([np.nan], np.float32))
    assert info["supervisor_status"] == "no_safe_action" and info["fallback"] == "stop"
    assert info["applied_speed"] == 0.0 and base.v == 0.0
    assert reward == -1.0 and terminated
    assert env.no_safe_action == 1


def test_a_start_without_a_safe_action_moves_forward_along_the_centerline():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, UnsafeBefore(1.0))
    obs, info = env.reset(seed=0)
    assert base.x == pytest.approx(1.0) and info["start_shift"] == pytest.approx(1.0)
    assert base.v == pytest.approx(2.0)  # at the driving speed still
    _, reward, terminated, _, info = env.step(np.array([0.0], np.float32))
    assert info["supervisor_status"] == "safe" and reward == 0.0 and not terminated
    # a safe start stays where it is; an explicit pose is taken as given, safe or not
    env = SupervisorWrapper(FakeCorridorEnv(), FakeSupervisor())
    assert env.reset(seed=0)[1]["start_shift"] == 0.0
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, UnsafeBefore(1.0))
    env.reset(options={"pose": (0.2, 0.0, 0.0)})
    assert base.x == pytest.approx(0.2)


def test_a_track_without_a_safe_start_is_an_error():
    env = SupervisorWrapper(FakeCorridorEnv(), UnsafeBefore(math.inf))
    with pytest.raises(SupsafeError, match="no pose along the centerline of map 'fake'.*kernel does not cover"):
        env.reset(seed=0)


def test_a_car_stopped_for_good_is_reset_not_continued():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, FakeSupervisor())
    env.reset(seed=0)
    env.step(np.array([0.0], np.float32))
    _, reward, terminated, _, info = env.step(np.array([np.nan], np.float32))  # no safe action: a stop
    assert info["supervisor_status"] == "no_safe_action" and base.v == 0.0
    assert reward == -1.0 and terminated and info["stopped"] is True
    resets = base.resets
    _, info = env.reset()
    assert base.resets == resets + 1 and "continued" not in info and base.x == 0.0  # back at the start
    # an ordinary intervention continues (the car still moves)
    _drift_to_wall(env)
    resets = base.resets
    assert env.reset()[1].get("continued") is True and base.resets == resets


def test_a_collision_under_the_wrapper_ends_the_car_episode():
    class Blind(FakeSupervisor):
        def supervise(self, state, steer, speed):  # approves everything
            from types import SimpleNamespace

            from supsafe import _core

            return SimpleNamespace(steer=steer, speed=speed, status=_core.SupervisorStatus.SAFE,
                                   fallback=_core.Fallback.NONE, mode=-1, intervened=False)

    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, Blind())
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, _, info = env.step(np.array([1.0], np.float32))
        if terminated:
            break
    assert info["collision"] and reward == -1.0 and env.crashes == 1
    resets = base.resets
    env.reset()
    assert base.resets == resets + 1  # a crash is a real reset, not a continuation


def test_wrapper_snapshot_restores_the_continuation_state():
    base = FakeCorridorEnv()
    env = SupervisorWrapper(base, FakeSupervisor())
    env.reset(seed=0)
    _drift_to_wall(env)
    snap = snapshot_env(env)
    env.reset(seed=3)
    env.step(np.array([0.2], np.float32))
    restore_env(env, snap)
    obs, info = env.reset()
    assert info.get("continued") is True
    assert env.interventions == 1


def test_baseline_reward_values_on_a_scripted_path():
    base = FakeCorridorEnv()
    env = BaselineReward(base, max_episode_steps=1000)
    env.reset(seed=0)
    step_len = base.speed * base.period  # straight ahead: 0.2 m per step
    rewards = []
    for _ in range(int(LAP_LENGTH / step_len) + 5):
        _, r, terminated, truncated, info = env.step(np.array([0.0], np.float32))
        rewards.append(r)
        assert not terminated and not truncated
    rewards = np.array(rewards)
    lap_step = int(np.argmax(rewards > 0.5))
    assert rewards[lap_step] == pytest.approx(1.0 + step_len / LAP_LENGTH, rel=1e-6)
    others = np.delete(rewards, lap_step)
    np.testing.assert_allclose(others, step_len / LAP_LENGTH, rtol=1e-6)
    assert (lap_step + 1) * step_len == pytest.approx(LAP_LENGTH, abs=1.5 * step_len)  # float sums
    # a crash: -1 and terminated
    while True:
        _, r, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        if terminated:
            break
    assert r == -1.0 and info["collision"] and env.crashes == 1


def test_baseline_truncates_after_max_episode_steps():
    env = BaselineReward(FakeCorridorEnv(), max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.array([0.0], np.float32))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(SupsafeError):
        BaselineReward(FakeCorridorEnv(), max_episode_steps=0)


def test_stable_baselines3_td3_trains_through_the_wrapper():
    sb3 = pytest.importorskip("stable_baselines3")
    import torch

    env = SupervisorWrapper(FakeCorridorEnv(), FakeSupervisor())
    model = sb3.TD3("MlpPolicy", env, learning_starts=50, buffer_size=1000, policy_kwargs={"net_arch": [32, 32]},
                    seed=0, device="cpu", verbose=0)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks: more threads only add contention on a shared machine
    try:
        model.learn(total_timesteps=300)
    finally:
        torch.set_num_threads(threads)
    assert env.steps == 300
    assert env.crashes == 0
    assert env.interventions > 0
    assert math.isfinite(float(model.predict(np.zeros(3, np.float32), deterministic=True)[0][0]))


def _real(profile="paper"):
    pytest.importorskip("supsafe.sim.env")
    from supsafe.safety.supervisor import make_supervisor
    from supsafe.sim.env import F1TenthEnv
    from supsafe.track.maps import load_map

    track = load_map("lab17", require_centerline=True)
    return track, F1TenthEnv(track_map=track, time_limit=None), make_supervisor(track, profile=profile)


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped")
def test_gymnasium_env_checker_accepts_both_wrappers(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path))
    from gymnasium.utils.env_checker import check_env

    track, env, sup = _real()
    check_env(SupervisorWrapper(env, sup), skip_render_check=True)
    from supsafe.sim.env import F1TenthEnv

    check_env(BaselineReward(F1TenthEnv(track_map=track), max_episode_steps=50), skip_render_check=True)


def test_random_actions_on_a_shipped_map_are_kept_safe_and_the_car_is_not_reset(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path))
    track, env, sup = _real()
    w = SupervisorWrapper(env, sup)
    obs, info = w.reset(seed=0)
    assert info["speed"] == pytest.approx(sup.speed)  # starts at the certified speed
    rng = np.random.default_rng(0)
    continued = 0
    for _ in range(400):
        obs, reward, terminated, truncated, info = w.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert not info["collision"]
        if terminated:
            assert info["intervened"] and reward == -1.0
            state = env.vehicle_state()
            obs2, info2 = w.reset()
            assert info2.get("continued") is True
            np.testing.assert_array_equal(env.vehicle_state(), state)
            np.testing.assert_array_equal(obs2, obs)
            continued += 1
    assert continued > 0 and w.crashes == 0


class _CountingWrapper(gym.Wrapper):
    """Counts the steps and resets that reach it (a wrapper that passes actions on unread)."""

    def __init__(self, env):
        super().__init__(env)
        self.step_calls = 0
        self.reset_calls = 0
        self.actions = []

    def step(self, action):
        self.step_calls += 1
        self.actions.append(action)
        return self.env.step(action)

    def reset(self, **kwargs):
        self.reset_calls += 1
        return self.env.reset(**kwargs)


def test_the_supervised_command_goes_through_the_wrappers_in_between():
    base = FakeCorridorEnv()
    counting = _CountingWrapper(base)
    limited = gym.wrappers.TimeLimit(counting, max_episode_steps=7)
    env = SupervisorWrapper(limited, FakeSupervisor())
    env.reset(seed=0)
    assert counting.reset_calls == 1
    truncated = False
    for _ in range(7):
        _, _, terminated, truncated, info = env.step(np.array([0.05], np.float32))
        assert not terminated
    # every supervised step reached the inner wrappers, as the command that was applied
    assert counting.step_calls == 7 and truncated  # the time limit counted the supervised steps
    assert all(isinstance(a, DriveCommand) for a in counting.actions)
    last = counting.actions[-1]
    assert last.speed == info["applied_speed"] and last.steer == pytest.approx(0.05 * base.max_steer)
    env.reset()  # a time limit ends the car's episode: a real reset, through the chain again
    assert counting.reset_calls == 2 and limited._elapsed_steps == 0


def test_helpers_read_and_reset_through_the_chain():
    track = load_map("lab17")
    inner = _CountingWrapper(F1TenthEnv(track_map=track))
    env = gym.wrappers.TimeLimit(inner, max_episode_steps=50)
    obs, info = reset_pose(env, track.start_pose, 2.0)
    assert inner.reset_calls == 1 and info["speed"] == pytest.approx(2.0)
    state = true_state(env)
    assert state.shape == (7,) and state[3] == pytest.approx(2.0)
    assert pending_steer(env) == 0.0
    step_command(env, 0.1, 1.5)
    assert inner.step_calls == 1 and env._elapsed_steps == 1
    assert inner.actions == [DriveCommand(0.1, 1.5)]
    assert track_length(env) == pytest.approx(track.centerline.length)
