"""The speed study (`supsafe reproduce speed`): its configuration, the supervised progress reward, and
a tiny end-to-end study on a shipped map (one seed, a few hundred steps, a coarse parking speed kernel) that
writes a results.json row per method and the figures."""

import json

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.td3 import TD3Config
from supsafe.rl.training import TrainConfig
from supsafe.studies.speed import SPEED_METHODS, SpeedStudyConfig, study_method


def test_quick_version_is_the_same_pipeline_smaller():
    full, quick = SpeedStudyConfig(), SpeedStudyConfig.quick_version()
    assert full.maps == ("aut", "esp", "gbr", "mco") and full.seeds == quick.seeds == 3
    assert quick.quick and quick.maps == ("lab17", "lab65")
    assert quick.supervisor_steps < full.supervisor_steps and quick.baseline_steps < full.baseline_steps
    with pytest.raises(SupsafeError, match="seeds must be a positive integer"):
        SpeedStudyConfig(seeds=0).validate()
    with pytest.raises(SupsafeError, match="at least one map"):
        SpeedStudyConfig(maps=()).validate()
    with pytest.raises(SupsafeError, match="max_speed must be a positive number"):
        SpeedStudyConfig(maps=("lab17",), max_speed=-1.0).validate()
    for methods in ((), ("supervised_speed", "paper")):
        with pytest.raises(SupsafeError, match="methods must be some of supervised_2ms"):
            SpeedStudyConfig(maps=("lab17",), methods=methods).validate()


def test_a_study_of_some_methods_runs_only_those():
    from supsafe.studies.speed import _run_specs

    config = SpeedStudyConfig(maps=("lab17",), seeds=2, methods=("supervised_speed",), progress_reward=5.0,
                              step_cost=0.0).validate()
    specs = _run_specs(config, None)
    assert [s.name for s in specs] == ["lab17-supervised_speed-s0", "lab17-supervised_speed-s1"]
    assert specs[0].payload["config"]["progress_reward"] == 5.0 and specs[0].payload["config"]["step_cost"] == 0.0
    assert len(_run_specs(SpeedStudyConfig(maps=("lab17",), seeds=2), None)) == 2 * len(SPEED_METHODS)


def test_an_empty_speed_kernel_gets_finer_heading_bins_for_that_map_only(monkeypatch):
    """A map whose speed kernel is empty at the study's parameters (GBR since the sound switch sampling) has its
    speed-choosing runs use FINER_HEADINGS bins; the other methods and maps keep theirs."""
    from types import SimpleNamespace

    from supsafe.safety import coverage, kernel_cache
    from supsafe.studies.speed import FINER_HEADINGS, _finer_speed_kernels, _run_specs

    built = []

    def fake_get_kernel(track, params, **kwargs):
        built.append((track.name, params.headings))
        return SimpleNamespace(empty=track.name == "lab65"), {}

    monkeypatch.setattr(kernel_cache, "get_kernel", fake_get_kernel)
    monkeypatch.setattr(coverage, "centerline_coverage",
                        lambda kernel, track: SimpleNamespace(fraction=1.0, describe=lambda: "covered 100 %"))
    lines = []
    config = SpeedStudyConfig(maps=("lab17", "lab65"), seeds=2).validate()
    specs, finer = _finer_speed_kernels(_run_specs(config, None), lines.append)
    assert finer == ["lab65"] and built == [("lab17", 61), ("lab65", 61)]  # one kernel per map
    assert lines == [f"speed kernel of lab65 at 61 heading bins is empty: its speed-choosing runs use {FINER_HEADINGS}"]
    for spec in specs:
        headings = spec.payload["config"].get("kernel_headings")
        want = FINER_HEADINGS if spec.name.startswith("lab65-supervised_speed") else None
        assert headings == want, spec.name
        tc = TrainConfig.from_dict(spec.payload["config"])
        if want is not None:
            assert tc.supervisor_kernel_params().headings == FINER_HEADINGS
    with pytest.raises(SupsafeError, match="kernel_headings are the speed kernel's"):
        TrainConfig(kernel_headings=121).validate()


def test_the_cli_passes_methods_and_the_reward(monkeypatch, tmp_path, capsys):
    from supsafe.cli import reproduce
    from supsafe.cli.main import main

    seen = {}

    def fake_study(config, out, **kwargs):
        seen["config"] = config
        raise SupsafeError("stopped here")

    monkeypatch.setattr(reproduce, "run_speed_study", fake_study)
    rc = main(["reproduce", "speed", "--out", str(tmp_path / "s"), "--methods", "supervised_speed",
               "supervised_2ms", "--progress-reward", "5", "--step-cost", "0"])
    assert rc != 0 and "stopped here" in capsys.readouterr().err
    config = seen["config"]
    assert config.methods == ("supervised_speed", "supervised_2ms")
    assert (config.progress_reward, config.step_cost) == (5.0, 0.0)
    for bad, message in ((["--progress-reward", "x"], "--progress-reward must be a number >= 0"),
                         (["--step-cost", "-1"], "--step-cost must be a number >= 0")):
        rc = main(["reproduce", "speed", "--out", str(tmp_path / "t"), *bad])
        err = capsys.readouterr().err
        assert rc != 0 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t").exists()


def test_progress_reward_is_the_supervised_methods_and_off_by_default():
    assert TrainConfig().progress_reward == 0.0
    TrainConfig(progress_reward=1.0, td3=TD3Config()).validate()
    with pytest.raises(SupsafeError, match="progress_reward is the supervised method's"):
        TrainConfig(method="baseline", progress_reward=1.0).validate()
    with pytest.raises(SupsafeError, match="non-negative number"):
        TrainConfig(progress_reward=float("nan")).validate()
    with pytest.raises(SupsafeError, match="give max_speed too"):
        TrainConfig(kernel_cells_per_metre=20.0).validate()


def test_the_speed_choosing_supervised_reward_is_the_measured_choice():
    # 2 per metre less 0.005 a step: the best of four rewards on lab17 and lab65 (docs/results.md)
    config = SpeedStudyConfig()
    assert (config.progress_reward, config.progress_reward_unit, config.step_cost) == (2.0, "metre", 0.005)
    assert config.step_cost / (1.0 - TD3Config().gamma) < 1.0  # standing for ever costs less than an intervention


def test_supervised_progress_reward_adds_progress_between_interventions():
    pytest.importorskip("supsafe.sim.env")
    from supsafe.rl.progress_reward import SupervisedProgressReward
    from supsafe.safety.supervisor import make_supervisor
    from supsafe.sim.env import F1TenthEnv
    from supsafe.sim.wrappers import SupervisorWrapper
    from supsafe.track.maps import load_map

    track = load_map("lab17", require_centerline=True)
    env = F1TenthEnv(track_map=track, time_limit=None)
    env = SupervisedProgressReward(SupervisorWrapper(env, make_supervisor(track, profile="paper")), 1.0)
    env.reset(seed=0)
    length = float(track.centerline.length)
    for _ in range(5):
        _, reward, _, _, info = env.step(np.zeros(1, dtype=np.float32))
        if info["intervened"]:
            assert reward == -1.0
        else:
            assert 0.0 < reward < 0.5 / length  # 2 m/s for 0.1 s: about 0.2 m of a lap, never the -1
    assert env.get_wrapper_state()["progress"] > 0.0


@pytest.mark.slow
def test_tiny_speed_study_end_to_end(tmp_path, monkeypatch):
    pytest.importorskip("supsafe.sim.env")
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    from supsafe.rl import train_config
    from supsafe.studies.speed import run_speed_study

    # The plumbing at test size: a live speed kernel (the default) of lab17 is empty below about
    # 40 cells/m and 9 steering levels (a 30+ s build), so this test builds the parking kernel (live=0)
    # of the same coarse grid, in this process (jobs=1, so the patched parameters reach the runs too).
    # The live kernel's study is `supsafe reproduce speed --quick` (docs/results.md).
    speed_params = train_config.speed_kernel_params
    monkeypatch.setattr(train_config, "speed_kernel_params", lambda *a, **kw: speed_params(*a, **kw, live=0))
    config = SpeedStudyConfig(maps=("lab17",), seeds=1, supervisor_steps=300, baseline_steps=300, eval_laps=1,
                              max_speed=2.0, speeds=2, kernel_cells_per_metre=10.0, kernel_modes=3, select_rounds=0,
                              constant_kernel_profile="paper", jobs=1)
    result = run_speed_study(config, tmp_path / "study", log=lambda m: None)
    rows = json.loads((tmp_path / "study" / "results.json").read_text())["runs"]
    assert sorted(study_method(r) for r in rows) == sorted(SPEED_METHODS)
    by = {study_method(r): r for r in rows}
    assert by["supervised_speed"]["train"]["training_crashes"] == 0
    for row in rows:
        assert {"success_rate", "lap_time_s", "mean_speed_m_s", "max_speed_m_s"} <= set(row["eval"])
        assert "interventions" in row["train"] and "training_crashes" in row["train"]
    assert by["supervised_2ms"]["eval"]["max_speed_m_s"] == pytest.approx(2.0, abs=0.1)
    assert by["supervised_speed"]["eval"]["max_speed_m_s"] <= 2.0 + 0.1
    assert set(result["figures"]) == {"speed_paths_lab17", "lap_times", "interventions_training"}
    for path in result["figures"].values():
        assert path.is_file() and path.stat().st_size > 1000
    report = result["report"].read_text()
    assert "| lab17 | supervised, chooses speed |" in report and "![lap_times](figures/lap_times.png)" in report
    assert "else 2 x progress [m] - 0.005 per step" in report
    from supsafe.rl.run_dir import load_run_config

    chosen = load_run_config(by["supervised_speed"]["run_dir"])
    assert (chosen.progress_reward, chosen.progress_reward_unit, chosen.step_cost) == (2.0, "metre", 0.005)
    paper = load_run_config(by["supervised_2ms"]["run_dir"])
    assert (paper.progress_reward, paper.step_cost) == (0.0, 0.0)  # the paper's reward
