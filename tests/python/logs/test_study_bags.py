"""`reproduce sim|real --log-format mcap`: every training run of a study is a ROS 2 bag, and each
online run of the real-car study records what it heard and sent."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("mcap")
pytest.importorskip("rosbags")

from supsafe.logs.bag_reader import Bag  # noqa: E402
from supsafe.rl.step_log import read_log  # noqa: E402
from supsafe.studies.real import RealStudyConfig  # noqa: E402
from supsafe.studies.sim import StudyConfig, run_study  # noqa: E402


def test_a_bad_log_format_is_refused():
    with pytest.raises(Exception, match="log format"):
        StudyConfig(log_format="xml").validate()
    with pytest.raises(Exception, match="log_format"):
        RealStudyConfig(log_format="jsonl").validate()


@pytest.mark.slow
def test_every_run_of_a_study_is_a_bag(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    cfg = StudyConfig(maps=("lab17",), seeds=1, baseline_steps=200, supervisor_steps=200, eval_laps=1, jobs=1,
                      kernel_profile="paper", select_rounds=0, log_format="mcap")
    result = run_study(cfg, tmp_path / "study", log=lambda m: None)
    runs = sorted((tmp_path / "study" / "runs").iterdir())
    assert len(runs) == 2 and not result["failed"]
    for run in runs:
        assert (run / "log.mcap").is_file() and (run / "metadata.yaml").is_file()
        assert not (run / "log.csv").exists()
        assert len(read_log(run)["step"]) == 200  # every step once, rebuilt from the bag


@pytest.mark.slow
def test_the_real_study_records_its_online_runs(tmp_path):
    out = tmp_path / "real"
    cmd = [sys.executable, "-m", "supsafe", "reproduce", "real", "--out", str(out), "--quick", "--simulated-clock",
           "--baseline-steps", "200", "--train-laps", "0.05", "--test-laps", "1", "--schedules", "paper",
           "--kernel-profile", "paper", "--log-format", "mcap", "--json"]
    env = {**os.environ, "SUPSAFE_CACHE_DIR": str(tmp_path / "cache")}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    json.loads(res.stdout.strip().splitlines()[-1])
    assert (out / "baseline" / "log.mcap").is_file()
    bag = out / "online-paper" / "online.mcap"
    assert bag.is_file()
    with Bag(bag) as opened:
        assert {"/scan", "/drive"} <= set(opened.topics)
