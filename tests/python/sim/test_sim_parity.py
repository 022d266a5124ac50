"""Parity with f1tenth_gym (f110_gym 0.2.1) through the code `supsafe sim replay` runs: the
recordings in ../shared/reference/f1tenth_gym are replayed open loop with --gym-compat."""

from __future__ import annotations

import numpy as np
import pytest

from supsafe.cli.main import main
from supsafe.sim.simulator import SimSettings, make_simulator, replay
from supsafe.track.maps import load_map

RECORDINGS = ["aut_const_RK4", "aut_pp_RK4", "aut_pp_Euler", "gbr_pp_RK4"]
_cache: dict = {}


def _run(shared_dir, name):
    if name not in _cache:
        rec = dict(np.load(shared_dir / "reference" / "f1tenth_gym" / f"{name}.npz"))
        track = load_map(shared_dir / "maps" / str(rec["map"]) / f"{rec['map']}.yaml", binarize="gym")
        every = int(np.diff(rec["scan_step"])[0]) if "scan_step" in rec else 1
        res = replay(track, rec["action"], rec["pose0"], integrator=str(rec["integrator"]), gym_compat=True,
                     scans_every=every)
        _cache[name] = (rec, res)
    return _cache[name]


@pytest.mark.parametrize("name", RECORDINGS)
def test_states_match_over_the_first_3_s_and_every_step(shared_dir, name):
    rec, res = _run(shared_dir, name)
    err = np.abs(res.states - rec["state"])
    assert err[:300].max() < 1e-3  # the first 3 s within 1 mm (and rad, m/s)
    assert err.max() < 1e-3, f"worst step {int(np.argmax(err.max(axis=1)))}"


@pytest.mark.parametrize("name", RECORDINGS)
def test_scans_match(shared_dir, name):
    rec, res = _run(shared_dir, name)
    steps = rec["scan_step"] if "scan_step" in rec else np.arange(len(rec["scans"]))
    np.testing.assert_array_equal(res.scan_step, steps)
    err = np.abs(res.scans - rec["scans"]).ravel()
    assert np.median(err) <= 0.01
    assert np.percentile(err, 99) <= 0.05


def test_ttc_collision_flag_of_the_wall_run(shared_dir):
    rec, res = _run(shared_dir, "aut_const_RK4")
    first = int(np.flatnonzero(res.collision)[0])
    assert abs(first - 122) <= 3
    assert first == int(np.flatnonzero(rec["collision"])[0])
    np.testing.assert_array_equal(res.collision, rec["collision"] > 0)


def test_exact_beam_angles_are_close_but_not_gym(shared_dir):
    # Without the angle table the scans are geometrically exact: most beams agree with f1tenth_gym
    # to the cell, a few move by more (its beams point up to 2π/2000 rad off).
    rec = dict(np.load(shared_dir / "reference" / "f1tenth_gym" / "aut_pp_RK4.npz"))
    track = load_map(shared_dir / "maps" / "aut" / "aut.yaml", binarize="gym")
    sim = make_simulator(track, SimSettings())
    errs = []
    for k in range(0, len(rec["scans"]), 25):
        s = rec["state"][rec["scan_step"][k]]
        sim.reset(0, s)
        errs.append(np.abs(sim.scan(0) - rec["scans"][k]))
    err = np.concatenate(errs)
    assert np.median(err) < 0.01
    assert err.max() > 0.05


def test_cli_replay_writes_the_recorded_states(shared_dir, tmp_path):
    rec = dict(np.load(shared_dir / "reference" / "f1tenth_gym" / "aut_const_RK4.npz"))
    actions = tmp_path / "actions.csv"
    np.savetxt(actions, rec["action"], delimiter=",", header="steer,speed", comments="", fmt="%.17g")
    out, scans = tmp_path / "states.csv", tmp_path / "scans.npz"
    yaml = shared_dir / "maps" / "aut" / "aut.yaml"
    rc = main(["sim", "replay", str(yaml), "--actions", str(actions), "--pose", *map(str, rec["pose0"]),
               "--integrator", "RK4", "--gym-compat", "-o", str(out), "--scans-every", "1",
               "--scans-out", str(scans)])
    assert rc == 0
    states = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "x,y,delta,v,yaw,yaw_rate,slip"
    assert np.abs(states - rec["state"]).max() < 1e-3
    z = np.load(scans)
    assert z["scans"].shape == (300, 1080)
    assert int(np.flatnonzero(z["collision"])[0]) == 122
