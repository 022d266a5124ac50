"""Parity of the vehicle model with f1tenth_gym (f110_gym 0.2.1) on its recorded rollouts.

Two checks per recording:
- open-loop replay of the first 3 s (300 steps) with the gym's protocol (rest at pose0, its extra
  zero-action reset step, its stop on the recorded collisions) stays within 1 mm in position;
- per-step consistency over the whole recording: from recorded state k, with the steering FIFO holding
  the commands the real run had pending, one step under the recorded action reproduces state k+1.
  Steps the gym flagged as collisions are excluded: there it zeroes speed, yaw, yaw rate and slip,
  which is the simulator's collision response, not the vehicle model (replay checks it separately).

The implementation matches to rounding (measured max error ~1e-14 m over 4000 steps); the
tolerances below leave room for a different libm or compiler, not for a modelling difference.
"""

import ast

import numpy as np
import pytest

from supsafe.sim import vehicle as V

RECORDINGS = ["aut_const_RK4", "aut_pp_Euler", "aut_pp_RK4", "gbr_pp_RK4"]
OPEN_LOOP_STEPS = 300
OPEN_LOOP_POS_TOL = 1e-3  # m
STEP_TOL = np.array([1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-8, 1e-9])  # per state entry; r is O(1) rad/s


def _load(shared_dir, name):
    path = shared_dir / "reference" / "f1tenth_gym" / f"{name}.npz"
    if not path.is_file():
        pytest.fail(f"reference recording missing: {path}")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}, path


def _angle_diff(a, b):
    return (a - b + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("name", RECORDINGS)
def test_recording_is_what_we_think(shared_dir, name):
    rec, _ = _load(shared_dir, name)
    assert str(rec["integrator"]) in ("RK4", "Euler")
    assert name.endswith(str(rec["integrator"]))
    assert float(rec["timestep"]) == 0.01
    assert ast.literal_eval(str(rec["params"])) == V.VehicleParams().to_dict()


@pytest.mark.parametrize("name", RECORDINGS)
def test_open_loop_replay_first_3_s(shared_dir, name):
    rec, path = _load(shared_dir, name)
    out = V.replay_recording(path)
    n = min(OPEN_LOOP_STEPS, len(rec["action"]))
    err = np.linalg.norm(out[:n, :2] - rec["state"][:n, :2], axis=1)
    assert err.max() < OPEN_LOOP_POS_TOL, f"max position error {err.max():.3e} m at step {err.argmax()}"
    # The whole state, not just the position, follows the recording.
    np.testing.assert_allclose(out[:n, [2, 3, 5, 6]], rec["state"][:n, [2, 3, 5, 6]], rtol=0, atol=1e-6)
    assert np.abs(_angle_diff(out[:n, 4], rec["state"][:n, 4])).max() < 1e-6


@pytest.mark.parametrize("name", RECORDINGS)
def test_per_step_consistency_whole_recording(shared_dir, name):
    rec, _ = _load(shared_dir, name)
    states, actions = rec["state"], rec["action"]
    pred = V.one_step_predictions(states, actions, integrator=str(rec["integrator"]),
                                  params=V.recording_params(rec), dt=float(rec["timestep"]))
    keep = ~(rec["collision"][1:] > 0)
    assert keep.sum() > 0.9 * len(keep)
    err = np.abs(pred - states[1:])
    err[:, 4] = np.abs(_angle_diff(pred[:, 4], states[1:, 4]))
    worst = err[keep].max(axis=0)
    assert (worst <= STEP_TOL).all(), f"per-step max abs errors {dict(zip(V.STATE_NAMES, worst))}"


def test_gym_zero_action_reset_step_is_a_no_op_from_rest(shared_dir):
    # From rest with a zero-filled FIFO the gym's extra reset step changes nothing for these poses,
    # so both protocols agree; the first recorded state is the one after the first recorded action.
    rec, _ = _load(shared_dir, "gbr_pp_RK4")
    a = V.replay(rec["action"][:10], rec["pose0"], gym_compat=True)
    b = V.replay(rec["action"][:10], rec["pose0"], gym_compat=False)
    np.testing.assert_array_equal(a, b)
    assert a[0, 3] == pytest.approx(rec["state"][0, 3], abs=1e-15)


def test_wrong_protocol_is_detected(shared_dir):
    # The check has teeth: no steering delay, or Euler for an RK4 run, misses the 1 mm bound.
    rec, path = _load(shared_dir, "aut_pp_RK4")
    n = OPEN_LOOP_STEPS
    for kwargs in ({"steer_delay_steps": 0}, {"integrator": "Euler"}):
        kw = {"integrator": "RK4", **kwargs}
        out = V.replay(rec["action"][:n], rec["pose0"], **kw)
        err = np.linalg.norm(out[:, :2] - rec["state"][:n, :2], axis=1).max()
        assert err > OPEN_LOOP_POS_TOL, kwargs
