"""The reality profile: nominal = the plain env bit for bit; each gap does what it says; snapshots;
bad profiles."""

import math

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.sim.env import F1TenthEnv
from supsafe.sim.reality import CAR_MODEL, RealityEnv, RealityProfile
from supsafe.track.maps import load_map


@pytest.fixture(scope="module")
def track():
    return load_map("lab17")


def straight_pose(track):
    return track.start_pose


def test_nominal_profile_steps_exactly_like_the_plain_env(track):
    a = F1TenthEnv(track_map=track, time_limit=None)
    b = RealityEnv(track_map=track, profile=RealityProfile.nominal(), time_limit=None)
    oa, _ = a.reset(options={"speed": 2.0})
    ob, _ = b.reset(options={"speed": 2.0})
    np.testing.assert_array_equal(oa, ob)
    rng = np.random.default_rng(0)
    for _ in range(8):  # random steering: crashes within ~10 steps, compare up to there
        act = rng.uniform(-0.2, 0.2, 1)
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        np.testing.assert_array_equal(a.vehicle_state(), b.vehicle_state())
        assert ra[1:4] == rb[1:4]


def _steer_trace(track, profile, command, steps):
    env = RealityEnv(track_map=track, profile=profile, time_limit=None)
    env.reset(options={"pose": track.start_pose, "speed": 0.0})
    env.hold(command, 0.0)
    out = []
    for _ in range(steps):
        env.advance(0.01)
        out.append(env.vehicle_state()[2])
    return np.array(out)


def test_extra_steering_delay_and_servo_offset(track):
    base = RealityProfile.nominal()
    nominal = _steer_trace(track, base, 0.2, 12)
    delayed = _steer_trace(track, base.with_(extra_steer_delay_steps=2), 0.2, 12)
    # two more physics steps before the steering starts to move
    first = lambda tr: int(np.flatnonzero(np.abs(tr) > 1e-9)[0])  # noqa: E731
    assert first(delayed) == first(nominal) + 2
    np.testing.assert_array_equal(delayed[2:], nominal[:-2])
    # a zero command steers by the trim error (the bang-bang actuator dithers around it in steps of
    # sv_max · dt = 0.032 rad), where the nominal car stays straight
    trimmed = _steer_trace(track, base.with_(servo_offset=0.02), 0.0, 30)
    assert np.all(_steer_trace(track, base, 0.0, 30) == 0.0)
    assert 0.01 < trimmed[-10:].mean() < 0.032 and trimmed.min() >= 0.0


def test_speed_controller_lag(track):
    def speeds(profile):
        env = RealityEnv(track_map=track, profile=profile, time_limit=None)
        env.reset(options={"pose": track.start_pose, "speed": 0.0})
        env.hold(0.0, 2.0)
        out = []
        for _ in range(30):
            env.advance(0.01)
            out.append(env.vehicle_state()[3])
        return np.array(out)

    fast = speeds(RealityProfile.nominal())
    slow = speeds(RealityProfile.nominal(speed_lag_s=0.15))
    assert np.all(slow <= fast + 1e-12) and slow[9] < 0.8 * fast[9]
    assert slow[-1] > 0.5 * fast[-1]  # it gets there, later


def test_friction_zones_are_the_floor_of_the_seed(track):
    p = RealityProfile(seed=4, friction_zones=5, mu_range=(0.4, 0.6))
    a = RealityEnv(track_map=track, profile=p, time_limit=None)
    b = RealityEnv(track_map=track, profile=p, time_limit=None)
    assert a.zone_mu == b.zone_mu and len(a.zone_mu) == 5
    assert all(0.4 <= m <= 0.6 for m in a.zone_mu)
    assert RealityEnv(track_map=track, profile=p.with_(seed=5), time_limit=None).zone_mu != a.zone_mu
    assert a.settings.vehicle_params().m == CAR_MODEL["m"]
    # driving around moves the car through the zones with its state
    a.reset(options={"speed": 2.0})
    import supsafe._core as core
    from supsafe.rl.evaluation import EvalConfig, run_laps

    pp = core.PurePursuit(track.centerline)
    zones = set()

    def policy(obs):
        x = a.vehicle_state()
        zones.add(a.zone)
        return np.array([pp.steer(x[0], x[1], x[4]) / 0.4])

    laps = run_laps(policy, a, track, EvalConfig(laps=1))
    assert laps[0].completed and not laps[0].crashed
    assert zones == set(range(5))


def test_lidar_noise_and_dropouts(track):
    env = RealityEnv(track_map=track, profile=RealityProfile.nominal(lidar_noise=0.02, lidar_dropout=0.2),
                     time_limit=None)
    clean = RealityEnv(track_map=track, profile=RealityProfile.nominal(), time_limit=None)
    env.reset(options={"speed": 0.0})
    clean.reset(options={"speed": 0.0})
    scan, ref = env.laser_scan(), clean.laser_scan()
    r = scan["ranges"]
    lost = ~np.isfinite(r)
    assert 0.15 < lost.mean() < 0.25
    diff = r[~lost] - ref["ranges"][~lost]
    assert 0.01 < diff.std() < 0.03
    assert scan["angle_min"] == pytest.approx(-2.35) and scan["range_max"] == 30.0
    # the observation repairs dropouts from neighbouring beams: finite, in [0, 1], near the clean one,
    # or "nothing seen" (1.0) in the rare case a beam's whole window was lost
    unseen = 0
    for _ in range(20):
        obs = env.observation()
        assert np.isfinite(obs).all() and obs.min() >= 0.0 and obs.max() <= 1.0
        near = np.abs(obs - clean.observation()) < 0.05
        assert np.all(near | (obs == 1.0))
        unseen += int((~near).sum())
    assert unseen <= 4


def test_odometry_is_late_and_noisy(track):
    prof = RealityProfile.nominal(pose_latency_s=0.05)
    env = RealityEnv(track_map=track, profile=prof, time_limit=None)
    env.reset(options={"speed": 2.0})
    env.hold(0.1, 2.0)
    truth = {}
    for k in range(20):
        env.advance(0.01)
        truth[k + 1] = env.vehicle_state()
    odo = env.odometry()
    assert odo["stamp"] == pytest.approx(env.time - 0.05)
    s = truth[15]
    assert (odo["x"], odo["y"]) == (s[0], s[1])
    assert odo["vx"] == pytest.approx(s[3] * math.cos(s[6]))
    noisy = RealityEnv(track_map=track, profile=prof.with_(pose_noise_xy=0.02), time_limit=None)
    noisy.reset(options={"speed": 2.0})
    xs = np.array([noisy.odometry()["x"] for _ in range(400)])
    assert 0.015 < xs.std() < 0.025


def test_period_jitter_varies_the_held_time(track):
    env = RealityEnv(track_map=track, profile=RealityProfile.nominal(period_jitter_s=0.01), time_limit=None)
    env.reset(options={"speed": 2.0})
    times = []
    for _ in range(40):
        t = env.time
        env.step_command(0.0, 0.0)
        times.append(env.time - t)
    times = np.round(np.array(times), 6)
    assert len(set(times)) > 1 and abs(times.mean() - 0.1) < 0.01


def test_snapshot_continues_identically(track):
    env = RealityEnv(track_map=track, profile=RealityProfile(seed=2), time_limit=None)
    env.reset(seed=1, options={"speed": 2.0})
    for _ in range(5):
        env.step(np.array([0.05]))
    snap = env.get_state()
    a = [env.step(np.array([0.02]))[0] for _ in range(5)] + [env.odometry()["x"]]
    env.set_state(snap)
    b = [env.step(np.array([0.02]))[0] for _ in range(5)] + [env.odometry()["x"]]
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)
    with pytest.raises(SupsafeError, match="RealityEnv snapshot"):
        env.set_state({k: v for k, v in snap.items() if k != "reality"})


@pytest.mark.parametrize("field,value,match", [
    ("mu_range", (0.6, 0.4), "mu_range"),
    ("mu_range", "slippery", "mu_range"),
    ("lidar_dropout", 1.0, "lidar_dropout"),
    ("friction_zones", 0, "friction_zones"),
    ("pose_latency_s", -0.1, "pose_latency_s"),
    ("speed_lag_s", math.nan, "speed_lag_s"),
    ("extra_steer_delay_steps", 1.5, "extra_steer_delay_steps"),
])
def test_bad_profiles_raise(track, field, value, match):
    with pytest.raises(SupsafeError, match=match):
        RealityEnv(track_map=track, profile=RealityProfile(**{field: value}))


def test_settings_come_from_the_profile(track):
    with pytest.raises(SupsafeError, match="profile"):
        RealityEnv(track_map=track, vehicle={"mu": 0.3})
    env = RealityEnv(track_map=track, time_limit=None)
    with pytest.raises(SupsafeError, match="reset"):
        env.advance(0.1)
