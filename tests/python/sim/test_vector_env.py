"""F1TenthVectorEnv: gymnasium's VectorEnv API, autoreset on the next step, and equality with N
single environments seeded alike."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import supsafe  # noqa: F401
from supsafe.errors import SupsafeError
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.vector_env import F1TenthVectorEnv
from supsafe.track.maps import DEFAULT_MAP, load_map


@pytest.fixture(scope="module")
def track():
    return load_map(DEFAULT_MAP)


@pytest.mark.parametrize("threads", [1, 2])
def test_equals_n_single_envs(track, threads):
    n = 5
    kw = dict(track_map=track, random_start=True, lidar_noise=0.01, time_limit=2.0)
    venv = F1TenthVectorEnv(n, num_threads=threads, **kw)
    envs = [F1TenthEnv(**kw) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=21)
    singles = [e.reset(seed=21 + i) for i, e in enumerate(envs)]
    np.testing.assert_array_equal(vobs, np.stack([o for o, _ in singles]))
    np.testing.assert_array_equal(vinfo["pose"], np.stack([i["pose"] for _, i in singles]))
    rng = np.random.default_rng(0)
    pending_reset = [False] * n
    resets = crashes = 0
    for k in range(60):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(a)
        for i, e in enumerate(envs):
            if pending_reset[i]:  # next-step autoreset: the action is ignored
                obs, _ = e.reset()
                rew, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, rew, term, trunc, info = e.step(a[i])
                assert vinfo["laps"][i] == info["laps"]
                assert vinfo["progress"][i] == info["progress"]
                crashes += term
            np.testing.assert_array_equal(vobs[i], obs, err_msg=f"step {k} env {i}")
            assert (vrew[i], vterm[i], vtrunc[i]) == (rew, term, trunc), (k, i)
            pending_reset[i] = term or trunc
    assert resets > 0 and crashes > 0  # both kinds of episode end were exercised


def test_spaces_and_info(track):
    venv = F1TenthVectorEnv(3, track_map=track, speed_action=True)
    assert venv.num_envs == 3
    assert venv.single_observation_space == gym.spaces.Box(0, 1, (20,), np.float32)
    assert venv.action_space.shape == (3, 2)
    assert venv.observation_space.shape == (3, 20)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 20) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (3,)
    assert term.dtype == bool and trunc.dtype == bool
    for key in ("pose", "speed", "progress", "laps", "lap_time", "collision", "time"):
        assert key in info and info["_" + key].all()
    assert info["pose"].shape == (3, 3)
    assert venv.vehicle_states().shape == (3, 7)
    venv.close()


def test_make_vec_and_reset_mask(track):
    venv = gym.make_vec("supsafe/F1Tenth-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        map=DEFAULT_MAP)
    assert isinstance(venv.unwrapped, F1TenthVectorEnv)
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.zeros((2, 1), np.float32))
    _, info = venv.reset(options={"reset_mask": np.array([True, False])})
    assert info["time"][0] == 0.0 and info["time"][1] == pytest.approx(0.5)


def test_bad_input(track):
    venv = F1TenthVectorEnv(2, track_map=track)
    with pytest.raises(SupsafeError, match="reset"):
        venv.step(np.zeros((2, 1)))
    venv.reset(seed=0)
    with pytest.raises(SupsafeError, match="finite"):
        venv.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(SupsafeError, match="shape"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(SupsafeError):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(SupsafeError):
        F1TenthVectorEnv(0, track_map=track)
    # Clipped like the single env.
    a = venv.step(np.full((2, 1), 9.0))[0]
    venv.reset(seed=0)
    b = venv.step(np.full((2, 1), 1.0))[0]
    np.testing.assert_array_equal(a, b)
