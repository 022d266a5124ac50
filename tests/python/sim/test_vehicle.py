"""The vehicle binding (supsafe._core) and its façade (supsafe.sim.vehicle): API, conversions, errors."""

import copy
import math
import pickle
import threading

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.sim import vehicle as V


def test_params_defaults_keywords_and_dict_roundtrip():
    p = V.VehicleParams()
    assert p.mu == 1.0489 and p.a_max == 9.51 and p.v_min == -5.0
    q = V.VehicleParams(mu=0.523, m=3.47)
    assert q.mu == 0.523 and q.m == 3.47 and q.lf == p.lf
    q.a_max = 8.5
    assert q.to_dict()["a_max"] == 8.5
    assert list(q.to_dict()) == V.VehicleParams.field_names()
    assert V.VehicleParams(**q.to_dict()) == q
    assert V.VehicleParams() != q
    assert pickle.loads(pickle.dumps(q)) == q
    assert copy.deepcopy(q) == q
    assert "mu=0.523" in repr(q)


def test_params_constructor_rejects_unknown_keyword():
    with pytest.raises(TypeError, match="a_mx"):
        V.VehicleParams(a_mx=1.0)


def test_validate_names_the_parameter():
    V.VehicleParams().validate()
    with pytest.raises(ValueError, match=r"VehicleParams\.mu"):
        V.VehicleParams(mu=-1.0).validate()
    with pytest.raises(ValueError, match=r"VehicleParams\.v_min"):
        V.VehicleParams(v_min=0.0).validate()
    with pytest.raises(ValueError, match="dt"):
        V.Vehicle(dt=0.0)
    with pytest.raises(ValueError, match="steer_delay_steps"):
        V.Vehicle(steer_delay_steps=V.MAX_STEER_DELAY + 1)
    with pytest.raises(ValueError, match=r"VehicleParams\.m "):
        V.Vehicle(V.VehicleParams(m=math.nan))


def test_params_from_dict():
    p = V.params_from_dict({"mu": 0.523, "a_max": 8.5}, m=3.47)
    assert (p.mu, p.a_max, p.m) == (0.523, 8.5, 3.47)
    assert V.params_from_dict() == V.VehicleParams()
    with pytest.raises(SupsafeError, match="unknown vehicle parameter.*'a_mx'"):
        V.params_from_dict({"a_mx": 8.5})
    with pytest.raises(SupsafeError, match="'mu' must be a number"):
        V.params_from_dict({"mu": "high"})
    with pytest.raises(SupsafeError, match="'mu' must be a number"):
        V.params_from_dict({"mu": True})
    with pytest.raises(SupsafeError, match=r"VehicleParams\.s_max"):
        V.params_from_dict({"s_max": 2.0})
    with pytest.raises(SupsafeError, match="mapping"):
        V.params_from_dict([("mu", 1.0)])


def test_integrator_from_name():
    assert V.integrator_from_name("rk4") is V.Integrator.RK4
    assert V.integrator_from_name(" Euler") is V.Integrator.Euler
    assert V.integrator_from_name(V.Integrator.Euler) is V.Integrator.Euler
    with pytest.raises(SupsafeError, match="unknown integrator"):
        V.integrator_from_name("midpoint")


def test_vehicle_state_step_and_fifo():
    car = V.Vehicle()
    assert car.state.dtype == np.float64 and car.state.shape == (7,)
    assert car.integrator is V.Integrator.RK4 and car.dt == 0.01 and car.steer_delay_steps == 2
    car.reset([0, 0, 0, 0, 0, 0, 0])
    car.step(0.3, 2.0)
    assert car.state[3] == pytest.approx(0.01902, abs=1e-12)
    np.testing.assert_array_equal(car.pending_steer, [0.0, 0.3])
    car.reset(np.zeros(7), [0.2, -0.1])
    np.testing.assert_array_equal(car.pending_steer, [0.2, -0.1])
    car.reset(np.zeros(7), 0.1)
    np.testing.assert_array_equal(car.pending_steer, [0.1, 0.1])
    # The state property is a copy: writing to it does not change the car.
    s = car.state
    s[0] = 99.0
    assert car.state[0] == 0.0
    # So are params (fixed and validated at construction).
    car.params.mu = -1.0
    assert car.params.mu == V.VehicleParams().mu


def test_reset_rejects_bad_shapes():
    car = V.Vehicle()
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        car.reset(np.zeros(6))
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        car.reset(np.zeros((7, 1)))
    with pytest.raises(ValueError, match="pending_steer"):
        car.reset(np.zeros(7), [0.1, 0.2, 0.3])


def test_rollout_equals_repeated_steps_and_advances_the_car():
    rng = np.random.default_rng(0)
    actions = np.column_stack([rng.uniform(-0.4, 0.4, 200), rng.uniform(0, 4, 200)])
    a = V.Vehicle(integrator=V.Integrator.Euler)
    b = a.copy()
    a.reset(np.zeros(7))
    b.reset(np.zeros(7))
    states = a.rollout(actions)
    assert states.shape == (200, 7) and states.dtype == np.float64
    for k, (steer, speed) in enumerate(actions):
        b.step(steer, speed)
        np.testing.assert_array_equal(b.state, states[k])
    np.testing.assert_array_equal(a.state, states[-1])
    # float32 and list inputs are converted.
    c = V.Vehicle(integrator=V.Integrator.Euler)
    c.reset(np.zeros(7))
    assert c.rollout(actions[:3].tolist()).shape == (3, 7)
    assert c.rollout(np.zeros((0, 2))).shape == (0, 7)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        c.rollout(np.zeros((5, 3)))


def test_rollout_on_independent_cars_in_threads():
    # rollout drops the GIL; two threads on independent cars must both finish and agree.
    actions = np.tile([[0.1, 3.0]], (20000, 1))
    cars = [V.Vehicle() for _ in range(2)]
    for car in cars:
        car.reset(np.zeros(7))
    results = [None, None]

    def work(i):
        results[i] = cars[i].rollout(actions)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_array_equal(results[0], results[1])


def test_copy_is_independent():
    car = V.Vehicle()
    car.reset(np.zeros(7))
    other = copy.copy(car)
    other.step(0.4, 3.0)
    np.testing.assert_array_equal(car.state, np.zeros(7))
    assert not np.array_equal(other.state, car.state)


def test_free_functions():
    p = V.VehicleParams()
    assert V.constrain_accel(1.0, 100.0, p) == p.a_max
    assert V.constrain_accel(p.v_max, 1.0) == 0.0
    assert V.constrain_steer_rate(p.s_max, 1.0) == 0.0
    assert V.constrain_steer_rate(0.0, -10.0) == p.sv_min
    u = V.actuator_input(0.3, 2.0, np.zeros(7))
    sv, acc = u
    assert sv == p.sv_max and acc == pytest.approx(2 * p.a_max / p.v_max * 2.0)
    f = V.dynamics(np.zeros(7), u.steer_rate, u.accel)
    assert f.shape == (7,) and f[2] == p.sv_max
    x1 = V.integrate(np.zeros(7), u, 0.01, V.Integrator.RK4, p)
    car = V.Vehicle(steer_delay_steps=0)
    car.reset(np.zeros(7))
    car.step(0.3, 2.0)
    np.testing.assert_array_equal(x1, car.state)
    assert "ActuatorInput(steer_rate=3.2" in repr(V.ActuatorInput(3.2, 1.0))


def test_kinematic_switch_exposed():
    assert V.KINEMATIC_SPEED == 0.5
    slow = V.dynamics([0, 0, 0.2, 0.49, 0, 7.0, 0.3], 0.0, 0.0)
    fast = V.dynamics([0, 0, 0.2, 0.5, 0, 7.0, 0.3], 0.0, 0.0)
    assert slow[6] == 0.0 and slow[4] == pytest.approx(0.49 / 0.3302 * math.tan(0.2))
    assert fast[4] == 7.0 and fast[6] != 0.0


def test_non_finite_commands_give_nan_state_without_raising():
    car = V.Vehicle()
    car.reset([0, 0, 0, 1.0, 0, 0, 0])
    car.step(0.0, math.nan)
    assert np.isnan(car.state[3])
    car.reset([0, 0, 0, 1.0, 0, 0, 0])
    states = car.rollout(np.array([[math.inf, 1.0], [0.0, 1.0], [0.0, 1.0]]))
    assert not np.isnan(states[1]).any()  # still in the 2-step FIFO
    assert np.isnan(states[2, 2])


def test_replay_protocol_and_errors():
    actions = np.tile([[0.1, 2.0]], (50, 1))
    out = V.replay(actions, [1.0, 2.0, 0.5])
    car = V.Vehicle()
    car.reset([1.0, 2.0, 0, 0, 0.5, 0, 0])
    car.step(0.0, 0.0)
    np.testing.assert_array_equal(out, car.rollout(actions))
    assert out[0, 3] == pytest.approx(0.01902)
    # The gym's reset step wraps a negative yaw before the first recorded step.
    wrapped = V.replay(actions[:1], [0, 0, -0.5], gym_compat=True)
    assert wrapped[0, 4] == pytest.approx(2 * math.pi - 0.5)
    euler = V.replay(actions, [0, 0, 0], integrator="Euler", params={"mu": 0.523})
    assert euler[0, 0] == 0.0  # Euler moves with the old speed
    with pytest.raises(SupsafeError, match="finite"):
        V.replay([[0.1, math.nan]], [0, 0, 0])
    with pytest.raises(SupsafeError, match="pose0"):
        V.replay(actions, [0, 0])
    with pytest.raises(SupsafeError, match=r"\(N, 2\)"):
        V.replay(np.zeros(4), [0, 0, 0])
    with pytest.raises(SupsafeError, match="unknown integrator"):
        V.replay(actions, [0, 0, 0], integrator="rk45")
    with pytest.raises(SupsafeError, match="dt"):
        V.replay(actions, [0, 0, 0], dt=-1.0)
    with pytest.raises(SupsafeError, match="one flag per action"):
        V.replay(actions, [0, 0, 0], collision=np.zeros(3))


def test_replay_collision_zeroes_speed_yaw_rate_slip():
    actions = np.tile([[0.2, 3.0]], (100, 1))
    flags = np.zeros(100, dtype=bool)
    flags[60] = True
    out = V.replay(actions, [0, 0, 0.3], collision=flags)
    free = V.replay(actions, [0, 0, 0.3])
    np.testing.assert_array_equal(out[:60], free[:60])
    np.testing.assert_array_equal(out[60, 3:], 0.0)
    np.testing.assert_array_equal(out[60, :3], free[60, :3])
    assert out[61, 3] == pytest.approx(2 * 9.51 / 20 * 3.0 * 0.01)  # restarts from rest: gain 2 at v = 0


def test_one_step_predictions_match_a_model_generated_run():
    rng = np.random.default_rng(1)
    actions = np.column_stack([rng.uniform(-0.4, 0.4, 300), rng.uniform(0.5, 5, 300)])
    states = V.replay(actions, [0, 0, 0])
    pred = V.one_step_predictions(states, actions)
    assert pred.shape == (299, 7)
    np.testing.assert_allclose(pred, states[1:], rtol=0, atol=1e-12)
    # A wrong delay is detected: the prediction differs.
    wrong = V.one_step_predictions(states, actions, steer_delay_steps=0)
    assert np.abs(wrong[:, 2] - states[1:, 2]).max() > 1e-3
    with pytest.raises(SupsafeError, match="states must have shape"):
        V.one_step_predictions(states[:-1], actions)


def test_replay_recording_from_mapping_and_bad_sources(tmp_path):
    actions = np.tile([[0.0, 1.0]], (20, 1))
    rec = {"action": actions, "pose0": np.zeros(3), "integrator": np.array("Euler"),
           "timestep": np.array(0.01), "params": np.array(str(V.VehicleParams().to_dict()))}
    np.testing.assert_array_equal(V.replay_recording(rec), V.replay(actions, [0, 0, 0], "Euler"))
    with pytest.raises(SupsafeError, match="lacks pose0"):
        V.replay_recording({"action": actions})
    with pytest.raises(SupsafeError, match="cannot read recording"):
        V.replay_recording(tmp_path / "missing.npz")
    bad = dict(rec, params=np.array("{'mu': 1.0, 'grip': 2.0}"))
    with pytest.raises(SupsafeError, match="'grip'"):
        V.replay_recording(bad)
    path = tmp_path / "rec.npz"
    np.savez(path, **rec)
    np.testing.assert_array_equal(V.replay_recording(path), V.replay_recording(rec))
