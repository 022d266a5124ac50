"""supsafe/F1Tenth-v0: spaces, gymnasium conformance, seeding, termination/truncation, info, options,
bad input, rendering, and the state access the supervisor and the hardware loop use."""

from __future__ import annotations

import pickle
import shutil

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import supsafe  # noqa: F401  (registers the env)
from supsafe.errors import SupsafeError
from supsafe.sim.env import F1TenthEnv
from supsafe.track.maps import DEFAULT_MAP, load_map

INFO_KEYS = {"pose", "speed", "steer", "progress", "s", "laps", "lap_times", "lap_time", "collision", "time"}


@pytest.fixture(scope="module")
def track():
    return load_map(DEFAULT_MAP)


def _rollout(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r, term, trunc, info["pose"].copy()))
        if term or trunc:
            break
    return out


def test_registered_and_paper_defaults(track):
    env = gym.make("supsafe/F1Tenth-v0", track_map=track)
    base = env.unwrapped
    assert isinstance(base, F1TenthEnv)
    assert base.observation_space == gym.spaces.Box(0.0, 1.0, (20,), np.float32)
    assert base.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert (base.max_steer, base.speed, base.substeps, base.range_scale) == (0.4, 2.0, 10, 10.0)
    assert base.period == pytest.approx(0.1)
    np.testing.assert_array_equal(base.beam_indices, np.round(np.linspace(0, 1079, 20)).astype(int))
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (20,)
    assert set(info) == INFO_KEYS
    assert info["speed"] == 0.0 and info["laps"] == 0 and info["lap_times"] == []
    obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert set(info) == INFO_KEYS
    assert info["time"] == pytest.approx(0.1)
    assert 0.0 < info["speed"] <= 2.0
    assert isinstance(r, float) and r > 0.0  # progress along the centerline
    env.close()
    env.close()  # idempotent


def test_check_env_passes(track):
    # Through gym.make so the env has a spec (check_env then also tries every render mode).
    check_env(gym.make("supsafe/F1Tenth-v0", map=DEFAULT_MAP, random_start=True, lidar_noise=0.01).unwrapped)
    check_env(gym.make("supsafe/F1Tenth-v0", map="lab17", speed_action=True).unwrapped)


def test_default_map_and_shipped_name():
    env = F1TenthEnv()
    assert env.track_map.name == DEFAULT_MAP
    assert F1TenthEnv("lab17").track_map.name == "lab17"


def test_seeding_is_reproducible(track):
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (40, 1)).astype(np.float32)
    runs = []
    for seed in (11, 11, 12):
        env = F1TenthEnv(track_map=track, random_start=True, lidar_noise=0.02)
        obs, info = env.reset(seed=seed)
        runs.append((obs, info["pose"], _rollout(env, actions)))
    (o1, p1, r1), (o2, p2, r2), (o3, p3, _) = runs
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(p1, p2)
    assert len(r1) == len(r2)
    for a, b in zip(r1, r2):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
    assert not np.array_equal(p1, p3)  # another seed, another start


def test_fixed_start_is_the_centerline_start(track):
    env = F1TenthEnv(track_map=track)
    _, info = env.reset(seed=1)
    np.testing.assert_allclose(info["pose"], track.start_pose)
    _, info = env.reset(options={"pose": (track.start_pose[0], track.start_pose[1], track.start_pose[2]),
                                 "speed": 1.5})
    assert info["speed"] == 1.5
    env2 = F1TenthEnv(track_map=track, start_pose=track.start_pose)
    np.testing.assert_allclose(env2.reset()[1]["pose"], track.start_pose)


def test_collision_terminates(track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    env.reset(seed=0)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(np.array([1.0], np.float32))  # full lock: into the wall
        if term:
            break
    assert term and not trunc
    assert info["collision"] is True and r == -1.0
    assert env.simulator.collides_at(*info["pose"])


def test_time_limit_truncates(track):
    env = F1TenthEnv(track_map=track, time_limit=0.5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(1, np.float32))[2:4] for _ in range(5)]
    assert flags[:4] == [(False, False)] * 4
    assert flags[4] == (False, True)


def test_laps_and_lap_times_on_the_small_loop():
    # Pure pursuit on the centerline laps lab17 (17 m) in well under the time limit.
    from supsafe._core import PurePursuit

    tm = load_map("lab17")
    env = F1TenthEnv(track_map=tm, time_limit=30.0)
    pp = PurePursuit(tm.centerline)
    env.reset(seed=0)
    info = None
    for _ in range(300):
        s = env.vehicle_state()
        steer = pp.steer(s[0], s[1], s[4])
        _, _, term, trunc, info = env.step_command(steer, 2.0)
        if info["laps"] >= 1 or term or trunc:
            break
    assert info["laps"] == 1, info
    assert len(info["lap_times"]) == 1 and info["lap_time"] == info["lap_times"][0]
    assert tm.centerline.length / 2.0 * 0.85 < info["lap_time"] < tm.centerline.length / 2.0 * 1.2
    assert info["progress"] >= tm.centerline.length


def test_actions_outside_the_space_are_clipped(track):
    a, b = F1TenthEnv(track_map=track), F1TenthEnv(track_map=track)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(5):
        oa = a.step(np.array([7.5], np.float32))
        ob = b.step(np.array([1.0], np.float32))
        np.testing.assert_array_equal(oa[0], ob[0])
    assert a.vehicle_state()[2] > 0.3  # steering went to the +0.4 rad limit


def test_speed_as_second_action(track):
    env = F1TenthEnv(track_map=track, speed_action=True, speed_range=(1.0, 3.0))
    assert env.action_space.shape == (2,)
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([0.0, 1.0], np.float32))
    assert info["speed"] == pytest.approx(3.0, abs=0.05)
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([0.0, -1.0], np.float32))
    assert info["speed"] == pytest.approx(1.0, abs=0.05)


def test_options_change_the_simulation(track):
    e1 = F1TenthEnv(track_map=track, integrator="Euler", beams=5, range_scale=5.0,
                    vehicle={"mu": 0.5}, collision="ttc")
    assert e1.observation_space.shape == (5,)
    assert e1.settings.vehicle_params().mu == 0.5
    obs, _ = e1.reset(seed=0)
    raw = e1.simulator.scan_beams(0, e1.beam_indices)
    np.testing.assert_allclose(obs, np.clip(raw / 5.0, 0, 1).astype(np.float32))
    noisy = F1TenthEnv(track_map=track, lidar_noise=0.05)
    clean = F1TenthEnv(track_map=track)
    assert not np.array_equal(noisy.reset(seed=0)[0], clean.reset(seed=0)[0])


@pytest.mark.parametrize("bad", [np.array([np.nan], np.float32), [np.inf], np.array([[0.1, 0.2]])])
def test_bad_actions_raise(track, bad):
    env = F1TenthEnv(track_map=track)
    env.reset(seed=0)
    before = env.vehicle_state()
    with pytest.raises(SupsafeError):
        env.step(bad)
    np.testing.assert_array_equal(env.vehicle_state(), before)  # nothing stepped
    with pytest.raises(SupsafeError):
        env.step_command(float("nan"), 2.0)


def test_step_before_reset_raises(track):
    with pytest.raises(SupsafeError, match="reset"):
        F1TenthEnv(track_map=track).step(np.zeros(1, np.float32))


def test_unknown_map_lists_the_shipped_maps():
    with pytest.raises(SupsafeError, match=r"shipped maps: .*lab17.*lab65"):
        F1TenthEnv("no_such_track")


def test_map_without_centerline(tmp_path, repo_dir):
    src = repo_dir / "maps" / "lab17"
    shutil.copy(src / "lab17.yaml", tmp_path / "bare.yaml")
    shutil.copy(src / "lab17.png", tmp_path / "lab17.png")
    with pytest.raises(SupsafeError, match="no centerline"):
        F1TenthEnv(str(tmp_path / "bare.yaml"))


def test_start_pose_in_a_wall(track):
    grid = track.grid
    free = np.asarray(grid.free_cells)
    j, i = np.argwhere(free == 0)[len(np.argwhere(free == 0)) // 2]
    x, y = grid.cell_center(int(i), int(j))
    env = F1TenthEnv(track_map=track)
    with pytest.raises(SupsafeError, match="inside a wall"):
        env.reset(options={"pose": (x, y, 0.0)})
    with pytest.raises(SupsafeError, match="inside a wall"):
        F1TenthEnv(track_map=track, start_pose=(-1e3, 0.0, 0.0)).reset()
    with pytest.raises(SupsafeError, match="unknown reset option"):
        env.reset(options={"psoe": (0, 0, 0)})


@pytest.mark.parametrize("kwargs", [{"beams": 0}, {"range_scale": 0.0}, {"substeps": 0}, {"speed_range": (2, 1)},
                                    {"integrator": "Verlet"}, {"collision": "maybe"}, {"vehicle": {"a_mx": 1.0}},
                                    {"lidar_noise": -1.0}, {"render_mode": "ascii"}, {"time_limit": -1.0}])
def test_bad_options_raise(track, kwargs):
    with pytest.raises(SupsafeError):
        F1TenthEnv(track_map=track, **kwargs)


def test_state_access_and_snapshots(track):
    env = F1TenthEnv(track_map=track, random_start=True, lidar_noise=0.01)
    env.reset(seed=5)
    for _ in range(7):
        env.step(np.array([0.2], np.float32))
    s = env.vehicle_state()
    assert s.shape == (7,) and s[3] > 1.0
    assert env.pending_steer().shape == (2,)
    np.testing.assert_allclose(env.pending_steer(), [0.08, 0.08])
    snap = pickle.loads(pickle.dumps(env.get_state()))
    ahead = _rollout(env, [np.array([-0.3], np.float32)] * 5)
    env.reset(seed=99)
    env.set_state(snap)
    again = _rollout(env, [np.array([-0.3], np.float32)] * 5)
    for a, b in zip(ahead, again):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[4], b[4])
    with pytest.raises(SupsafeError):
        env.set_state({"state": [0.0]})


def test_set_vehicle_state_continues_the_episode(track):
    env = F1TenthEnv(track_map=track)
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
    s = env.vehicle_state()
    s[0] += 0.05  # a measured state a little ahead
    env.set_vehicle_state(s)
    np.testing.assert_array_equal(env.vehicle_state(), s)
    _, _, _, _, info2 = env.step(np.zeros(1, np.float32))
    assert info2["time"] == pytest.approx(1.1)
    assert info2["progress"] > info["progress"] + 0.05
    with pytest.raises(SupsafeError):
        env.set_vehicle_state([np.nan] * 7)


class _HalfPlaneKernel:
    """Safe left of x = 0 (a stand-in with the ViabilityKernel's is_safe)."""

    def is_safe(self, x, y, yaw):
        return x < 0.0


def test_render_rgb_array_with_kernel(track):
    env = F1TenthEnv(track_map=track, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.attach_kernel(_HalfPlaneKernel())
    with_kernel = env.render()
    assert with_kernel.shape == frame.shape
    assert np.any(with_kernel != frame)
    arr = type("K", (), {})()
    arr.safe = np.ones((200, 200, 41), dtype=bool)
    arr.origin, arr.cell_size = (-5.0, -5.0), 0.05
    env.attach_kernel(arr)
    assert env.render().shape == frame.shape
    with pytest.raises(SupsafeError):
        env.attach_kernel(object())
    env.close()


def test_human_render_mode_needs_a_display(track, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    from supsafe.sim.render import display_available

    if display_available():
        pytest.skip("a display is available")
    assert "human" not in F1TenthEnv.metadata["render_modes"]
    with pytest.raises(SupsafeError, match="display"):
        F1TenthEnv(track_map=track, render_mode="human")
