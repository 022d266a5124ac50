"""`supsafe reproduce real` end to end, tiny: simulated clock, a few hundred baseline steps, a short
online stretch per schedule, one test lap per agent, environment and world."""

import json
import subprocess
import sys

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.online.recording import load_recording
from supsafe.studies.real import RealStudyConfig, _read_columns


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("real")
    cache = tmp_path_factory.mktemp("kernels")
    cmd = [sys.executable, "-m", "supsafe", "reproduce", "real", "--out", str(out / "study"), "--quick",
           "--simulated-clock", "--baseline-steps", "300", "--train-laps", "0.12", "--test-laps", "1",
           "--kernel-profile", "paper", "--json"]
    env = {**__import__("os").environ, "SUPSAFE_CACHE_DIR": str(cache)}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    return out / "study", summary, res.stderr


def test_the_study_writes_its_report_results_and_figures(study):
    out, summary, _ = study
    assert summary["report"] == str(out / "report.md")
    report = (out / "report.md").read_text()
    for text in ("## Online training", "## Test laps (supervisor removed)", "env 1 reality", "env 2 simulation",
                 "total curvature", "paper (env 1, car)", "65.7", "supervisor, paper schedule",
                 "supervisor, continuous schedule"):
        assert text in report, text
    for fig in ("training_rewards", "trajectories_env1_reality", "trajectories_env2_simulation",
                "online_training_paths"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 1000
    results = json.loads((out / "results.json").read_text())
    assert len(results["tests"]) == 3 * 2 * 2  # agents x environments x worlds
    assert {t["world"] for t in results["tests"]} == {"simulation", "reality"}
    assert len(results["zone_mu_env1"]) == 8


def test_online_training_is_supervised_and_logged(study):
    out, _, log = study
    results = json.loads((out / "results.json").read_text())
    paper, cont = results["training"]["supervisor-paper"], results["training"]["supervisor-continuous"]
    for s in (paper, cont):
        assert s["crashes"] == 0 and s["no_safe_action"] == 0
        assert s["laps"] >= 0.12 - 1e-6
        assert s["clock"] == "simulated"
        assert s["stored"] == s["transitions"] > 0  # nothing lost between the loop and the buffer
    assert paper["training_stops"] > 0 and cont["training_stops"] == 0
    assert paper["updates"] == 20 * paper["training_stops"]
    # every granted update ran, except the first tick's (nothing stored yet to learn from) and the
    # last tick's (the run ended before them)
    per_tick = RealStudyConfig().updates_per_tick
    assert cont["dropped_updates"] == per_tick
    assert cont["updates"] + cont["dropped_updates"] + per_tick == per_tick * cont["steps"]
    for schedule in ("paper", "continuous"):
        run = out / f"online-{schedule}"
        steps = _read_columns(run / "steps.csv")
        rec = load_recording(run / "recording.csv")
        assert len(rec["tick"]) == len(steps["tick"]) > 0 and rec["obs"].shape[1] == 20
        assert set(np.unique(steps["reward"])) <= {0.0, -1.0}
        assert (run / "agent.pt").is_file() and (run / "ticks.csv").is_file()
    assert "online paper" in log and "online continuous" in log


def test_an_existing_study_is_not_overwritten(study, tmp_path):
    from supsafe.studies.real import run_real_study

    out, _, _ = study
    with pytest.raises(SupsafeError, match="exists"):
        run_real_study(RealStudyConfig(), out)
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(SupsafeError, match="only replaces a previous study"):
        run_real_study(RealStudyConfig(), tmp_path, force=True)
    assert (tmp_path / "mine.txt").read_text() == "keep me"


@pytest.mark.parametrize("field,value,match", [
    ("baseline_steps", 0, "baseline_steps"),
    ("train_laps", -1.0, "train_laps"),
    ("schedules", ("sometimes",), "schedules"),
    ("mode", "fork", "mode"),
    ("reality", {"mu": 0.5}, "reality profile field"),
    ("reality", {"lidar_dropout": 2.0}, "lidar_dropout"),
])
def test_bad_study_configs_raise(field, value, match):
    with pytest.raises(SupsafeError, match=match):
        RealStudyConfig(**{field: value}).validate()
