"""The simulation study's plumbing: configuration, the shared-maps lookup, figures and report from
runs made on the fake corridor env, the CLI's bad input; and a tiny end-to-end study on a shipped
map when the simulator is built."""

import json

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.evaluation import EvalConfig, Validator, run_laps, save_laps, summarise
from supsafe.rl.td3 import TD3Config
from supsafe.rl.training import TrainConfig, train
from supsafe.sim.wrappers import BaselineReward, SupervisorWrapper
from supsafe.studies.sim import PAPER_MAPS, StudyConfig, make_figures, shared_maps_dir, write_report
from train_fakes import FakeCorridorEnv, FakeSupervisor


def test_quick_version_is_the_same_pipeline_smaller():
    full, quick = StudyConfig(), StudyConfig.quick_version()
    assert full.maps == quick.maps == PAPER_MAPS
    assert (full.seeds, full.baseline_steps, full.supervisor_steps, full.eval_laps) == (3, 40_000, 6_000, 20)
    assert quick.quick and quick.baseline_steps < full.baseline_steps and quick.supervisor_steps < full.supervisor_steps
    with pytest.raises(SupsafeError, match="seeds must be a positive integer"):
        StudyConfig(seeds=0).validate()
    with pytest.raises(SupsafeError, match="at least one map"):
        StudyConfig(maps=()).validate()


def test_missing_shared_maps_is_a_clear_error(tmp_path):
    with pytest.raises(SupsafeError, match="maps are not available"):
        shared_maps_dir(str(tmp_path / "nowhere"))


def test_shared_maps_dir_finds_the_papers_tracks(shared_dir):
    maps = shared_maps_dir(str(shared_dir))
    for name in PAPER_MAPS:
        assert (maps / name / f"{name}.yaml").is_file()


def _fake_results(tmp_path):
    """Runs of both methods on the fake corridor, labelled as map 'lab17' (for the map image)."""
    results = []
    for method in ("baseline", "supervisor"):
        for seed in range(2):
            run = tmp_path / "runs" / f"lab17-{method}-s{seed}"
            cfg = TrainConfig(map="lab17", method=method, steps=120, seed=seed, out_dir=str(run), progress=False,
                              tensorboard=False, td3=TD3Config(hidden_sizes=(8, 8), learning_starts=20),
                              select_every=60, select_laps=2)
            base = FakeCorridorEnv()
            env = SupervisorWrapper(base, FakeSupervisor()) if method == "supervisor" else BaselineReward(base, 100)
            validator = Validator(FakeCorridorEnv(), base.track_map,
                                  FakeSupervisor() if method == "supervisor" else None, laps=2, seed=seed)
            summary = train(cfg, env=env, validator=validator)
            evals = {}
            for key, who in (("eval", summary.pop("agent")), ("eval_last", summary.pop("last_agent"))):
                laps = run_laps(lambda o, a=who: a.act(o), FakeCorridorEnv(), base.track_map, EvalConfig(laps=2))
                save_laps(run / f"{key}_laps.npz", laps)
                evals[key] = summarise(laps, "lab17")
            results.append({"name": run.name, "map": "lab17", "method": method, "seed": seed, "run_dir": str(run),
                            "train": summary, **evals})
    return results


def test_figures_and_report_from_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))  # the kernel of the along-track figure
    results = _fake_results(tmp_path)
    figures = make_figures(results, tmp_path / "figures")
    assert set(figures) >= {"training_rewards", "lap_metrics", "steering", "trajectories_lab17",
                            "interventions_lab17", "kernel_along_track_lab17"}
    for path in figures.values():
        assert path.is_file() and path.stat().st_size > 1000
    report = write_report(StudyConfig(maps=("lab17",), seeds=2), results, figures, tmp_path / "report.md", 12.0)
    text = report.read_text()
    assert "| LAB17 | baseline |" in text and "| LAB17 | supervisor |" in text
    assert "Crashes during supervised training: **0**" in text
    assert "![lap_metrics](figures/lap_metrics.png)" in text
    assert "Agent selection, both methods: 12 rounds per run" in text
    sel = results[-1]["train"]["selection"]
    assert f"{sel['step']} {sel['actor']}" in text  # the selected snapshot of each run
    assert "## Test laps of the agents trained last (no selection)" in text
    assert "constant N(0, 0.1) (the paper)" in text
    assert "one every 4 step(s) in supervised runs, one every 1 step(s) in baseline runs" in text
    assert "## Where the supervised runs' interventions were" in text
    hits = sum(int(r["train"]["interventions"]) for r in results if r["method"] == "supervisor")
    assert f"| LAB17 | 2 | {hits} |" in text  # the table counts every intervention of the logs
    assert "![interventions_lab17](figures/interventions_lab17.png)" in text
    json.dumps(results, default=str)
    plain = write_report(StudyConfig(maps=("lab17",), seeds=2, select_rounds=0, exploration_noise_final=0.0), results,
                         figures, tmp_path / "plain.md", 12.0).read_text()
    assert "No agent selection" in plain and "trained last (no selection)" not in plain
    assert "linearly down to 0 at the last" in plain


def test_cli_reproduce_without_shared_maps(tmp_path, capsys):
    from supsafe.cli.main import main

    rc = main(["reproduce", "sim", "--out", str(tmp_path / "s"), "--shared", str(tmp_path / "none"), "--quick"])
    err = capsys.readouterr().err
    assert rc != 0 and "maps are not available" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, message", [
    (["--seeds", "0"], "--seeds must be a positive integer"),
    (["--jobs", "x"], "--jobs must be an integer"),
    (["--select-rounds", "-1"], "--select-rounds must be a non-negative integer"),
    (["--select-laps", "0"], "--select-laps must be a positive integer"),
    (["--noise-final", "loud"], "--noise-final must be a non-negative number"),
])
def test_cli_reproduce_bad_numbers(tmp_path, capsys, args, message):
    from supsafe.cli.main import main

    rc = main(["reproduce", "sim", "--out", str(tmp_path / "s"), *args])
    err = capsys.readouterr().err
    assert rc != 0 and message in err


def test_existing_study_directory_is_refused(tmp_path):
    from supsafe.studies.sim import run_study

    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "mine.txt").write_text("x")
    with pytest.raises(SupsafeError, match="exists"):
        run_study(StudyConfig(maps=("lab17",)), tmp_path / "s")
    with pytest.raises(SupsafeError, match="only replaces a previous study"):
        run_study(StudyConfig(maps=("lab17",)), tmp_path / "s", force=True)


@pytest.mark.slow
def test_tiny_study_end_to_end_on_a_shipped_map(tmp_path, monkeypatch):
    pytest.importorskip("supsafe.sim.env")
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    from supsafe.studies.sim import run_study

    cfg = StudyConfig(maps=("lab17",), seeds=1, baseline_steps=300, supervisor_steps=300, eval_laps=1, jobs=1,
                      kernel_profile="paper")  # builds in a tenth of a second
    result = run_study(cfg, tmp_path / "study", log=lambda m: None)
    assert result["report"].is_file()
    sup = [r for r in result["results"] if r["method"] == "supervisor"]
    assert sup and all(r["train"]["training_crashes"] == 0 for r in sup)
    assert np.isfinite(result["wall_s"])
