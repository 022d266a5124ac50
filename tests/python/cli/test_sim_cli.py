"""`supsafe sim replay` output and errors, and `supsafe bench env` keys (a tiny run)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from supsafe.cli.main import main


def _actions(path, rows, header=True):
    path.write_text(("steer,speed\n" if header else "") + "".join(f"{s},{v}\n" for s, v in rows))
    return path


def test_replay_writes_states_on_a_shipped_map(tmp_path, capsys):
    acts = _actions(tmp_path / "a.csv", [(0.1, 2.0)] * 50, header=False)
    out = tmp_path / "s.csv"
    assert main(["sim", "replay", "lab65", "--actions", str(acts), "--pose", "0", "0", "0",
                 "--integrator", "Euler", "-o", str(out)]) == 0
    states = np.loadtxt(out, delimiter=",", skiprows=1)
    assert states.shape == (50, 7)
    assert states[-1, 3] > 0.5 and states[-1, 0] > 0.1  # driving forward
    assert "wrote" in capsys.readouterr().out


def test_replay_matches_the_python_api(tmp_path):
    from supsafe.sim.simulator import replay
    from supsafe.track.maps import load_map

    rows = [(0.2 * np.sin(k / 10), 2.0) for k in range(80)]
    acts = _actions(tmp_path / "a.csv", rows)
    out, npz = tmp_path / "s.csv", tmp_path / "scans.npz"
    assert main(["sim", "replay", "lab17", "--actions", str(acts), "--pose", "0", "0", "0", "-o", str(out),
                 "--scans-every", "10", "--scans-out", str(npz)]) == 0
    res = replay(load_map("lab17"), np.array(rows), (0, 0, 0), scans_every=10)
    np.testing.assert_array_equal(np.loadtxt(out, delimiter=",", skiprows=1), res.states)
    z = np.load(npz)
    np.testing.assert_array_equal(z["scans"], res.scans)
    np.testing.assert_array_equal(z["scan_step"], np.arange(0, 80, 10))


@pytest.mark.parametrize("content, message", [
    ("0.1,2.0\nfoo,bar\n", "expected two numbers"),
    ("0.1,2.0,3.0\n", "expected 2 columns"),
    ("0.1,nan\n", "non-finite"),
    ("steer,speed\n", "no action rows"),
])
def test_replay_rejects_bad_action_files(tmp_path, capsys, content, message):
    acts = tmp_path / "a.csv"
    acts.write_text(content)
    rc = main(["sim", "replay", "lab17", "--actions", str(acts), "--pose", "0", "0", "0", "-o",
               str(tmp_path / "s.csv")])
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("supsafe: error:")
    assert not (tmp_path / "s.csv").exists()


def test_replay_argument_errors(tmp_path, capsys):
    acts = _actions(tmp_path / "a.csv", [(0.0, 1.0)])
    base = ["sim", "replay", "lab17", "--actions", str(acts), "--pose", "0", "0", "0", "-o", str(tmp_path / "s.csv")]
    assert main(base + ["--scans-every", "5"]) == 2
    assert "go together" in capsys.readouterr().err
    assert main(["sim", "replay", "nowhere", *base[3:]]) == 2
    assert "shipped maps" in capsys.readouterr().err
    assert main([*base[:4], str(tmp_path / "missing.csv"), *base[5:]]) == 2
    assert "not found" in capsys.readouterr().err
    assert main([*base[:6], "1e9", "0", "0", *base[9:]]) == 0  # off the map: a collided car, no error


def test_bench_env_reports_its_keys(capsys):
    assert main(["bench", "env", "--json", "--steps", "200", "--num-envs", "4", "--physics-steps", "20",
                 "--repeats", "1", "--map", "lab17"]) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("planner_steps_per_s", "vector_planner_steps_per_s", "physics_steps_per_s_1080"):
        assert figures[key] > 0
