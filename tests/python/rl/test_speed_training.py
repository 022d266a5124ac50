"""Agents that choose their speed, over one coarse kernel of (steering, speed) modes on a small generated
loop: the supervisor wrapper applies the agent's speed when safe and clamps it above the kernel's top; a
short supervised TD3 run with a 2-D action runs end to end without a crash; evaluation reports mean and
max speed."""

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.evaluation import EvalConfig, evaluate_agent
from supsafe.rl.td3 import TD3Config
from supsafe.rl.train_config import TrainConfig, default_speeds, speed_kernel_params
from supsafe.rl.training import make_training_env, train
from supsafe.safety.kernel import build_kernel
from supsafe.safety.supervisor import make_supervisor
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.wrappers import SupervisorWrapper
from supsafe.track.generator import generate_track, write_track
from supsafe.track.maps import load_map

TOP = 2.0  # the kernel's top speed [m/s]


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    yaml = write_track(generate_track(20.0, 1.5, 4), tmp_path_factory.mktemp("loop") / "loop")[0]
    return load_map(yaml)


@pytest.fixture(scope="module")
def speed_kernel(loop):
    # coarse, so the build takes seconds: 20 cells/m, 5 steering modes, 31 headings, 2 speed levels. At
    # this resolution a live kernel of the 1.5 m loop is empty; these tests are about the plumbing (the
    # agent's speed through the wrapper, TD3 with a 2-D action), so the parking kernel (live=0) does.
    params = speed_kernel_params(TOP, 2, cells_per_metre=20, modes=5, headings=31, live=0)
    kernel = build_kernel(loop, params=params)
    assert kernel.stats["safe_states"] > 0
    return kernel


def test_speed_kernel_params_default_levels():
    assert default_speeds(6.0) == 12 and default_speeds(0.6) == 2
    assert speed_kernel_params(3.0).speeds == 6


def test_wrapper_applies_the_agents_speed_when_safe_and_clamps_it_above_the_top(loop, speed_kernel):
    supervisor = make_supervisor(loop, speed_kernel)
    assert supervisor.speed_modes
    env = SupervisorWrapper(F1TenthEnv(track_map=loop, max_speed=2 * TOP, time_limit=None), supervisor)
    env.reset(seed=0)
    # 0 on the speed entry: half of 4 m/s = the kernel's top, straight ahead from the start: safe, as asked
    _, reward, _, _, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    assert info["supervisor_status"] == "safe" and reward == 0.0
    assert info["agent_speed"] == pytest.approx(TOP) and info["applied_speed"] == pytest.approx(TOP)
    np.testing.assert_allclose(info["applied_action"], info["agent_action"], atol=1e-6)
    # a lower speed is applied as asked, not replaced by the kernel's
    _, _, _, _, info = env.step(np.array([0.0, -0.5], dtype=np.float32))
    assert info["agent_speed"] == pytest.approx(1.0)
    if not info["intervened"]:
        assert info["applied_speed"] == pytest.approx(1.0)
    # +1: 4 m/s, above the kernel's top: clamped to it and reported as changed
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
    assert info["agent_speed"] == pytest.approx(2 * TOP)
    assert info["applied_speed"] <= TOP + 1e-9
    assert info["intervened"] and reward == -1.0 and terminated
    assert info["agent_action"].shape == (2,) and info["applied_action"].shape == (2,)


def test_a_constant_speed_kernel_still_refuses_the_agents_speed(loop):
    class ConstantSpeed:  # what the wrapper reads of a constant-speed supervisor
        speed, speed_modes = 2.0, False

    with pytest.raises(SupsafeError, match="constant speed"):
        SupervisorWrapper(F1TenthEnv(track_map=loop, max_speed=4.0), ConstantSpeed())


def test_short_supervised_run_with_speed_has_no_crash_and_evaluates_speed(loop, speed_kernel):
    config = TrainConfig(map=str(loop.yaml_path), steps=400, seed=1, max_speed=TOP, speeds=2, progress=False,
                         tensorboard=False, update_every=4,
                         td3=TD3Config(learning_starts=100, batch_size=32, hidden_sizes=(32, 32)))
    env, supervisor = make_training_env(config, loop, kernel=speed_kernel)
    assert env.action_space.shape == (2,)
    summary = train(config, env=env)
    assert summary["steps"] == 400 and summary["training_crashes"] == 0
    agent = summary["agent"]
    assert agent.act_dim == 2 and agent.obs_dim == 21
    metrics, laps = evaluate_agent(agent, loop, EvalConfig(laps=2, time_limit_s=8.0), supervisor=supervisor,
                                   max_speed=TOP)
    assert metrics["crashes"] == 0
    assert 0.0 <= metrics["mean_speed_m_s"] <= metrics["max_speed_m_s"] <= TOP + 0.1
    assert all(len(lap.speeds) == len(lap.steering) for lap in laps)
    with pytest.raises(SupsafeError, match="max_speed"):
        evaluate_agent(agent, loop, EvalConfig(laps=1))  # a speed-choosing agent needs max_speed
