"""supsafe sweep: the spec's checks, the grid's runs, and a tiny sweep end to end (resumed)."""

import json

import pytest

from supsafe.errors import SupsafeError
from supsafe.studies.sweep import check_sweep_spec, load_sweep_spec, sweep_runs

SPEC = {"maps": ["lab17"], "seeds": 2, "methods": {"supervisor": {"steps": 200}, "baseline": {"steps": 300}},
        "options": {"eval_laps": 1, "kernel_profile": "paper", "select_rounds": 0},
        "grid": {"update_every": [1, 2], "td3.actor_lr": [0.001]}}


def test_the_grid_is_every_combination_with_the_options_applied():
    runs = sweep_runs(check_sweep_spec(SPEC))
    assert len(runs) == 1 * 2 * 2 * 2
    names = [r.name for r in runs]
    assert "lab17-supervisor-s1-update_every=2-td3.actor_lr=0.001" in names and len(set(names)) == len(names)
    run = next(r for r in runs if r.name == "lab17-baseline-s0-update_every=2-td3.actor_lr=0.001")
    config = run.payload["config"]
    assert (config["steps"], config["update_every"], config["seed"], config["method"]) == (300, 2, 0, "baseline")
    assert config["td3"]["actor_lr"] == 0.001 and config["td3"]["buffer_size"] == 300 and config["select_every"] == 0
    assert run.payload["options"] == {"update_every": 2, "td3.actor_lr": 0.001}
    assert len({r.digest() for r in runs}) == len(runs)


@pytest.mark.parametrize("change, message", [
    ({"maps": []}, "maps must be a non-empty list"),
    ({"seeds": 0}, "seeds must be a positive count"),
    ({"seeds": [1, 1]}, "distinct"),
    ({"methods": ["ppo"]}, "unknown method 'ppo'"),
    ({"grid": {"update_every": 4}}, "grid.update_every must be a non-empty list"),
    ({"options": {"seed": 3}}, "seed is set by the sweep"),
    ({"colour": "red"}, "unknown key"),
])
def test_bad_specs_are_refused(change, message):
    with pytest.raises(SupsafeError, match=message):
        check_sweep_spec({**SPEC, **change})


def test_unknown_options_name_the_run():
    with pytest.raises(SupsafeError, match="lab17-supervisor-s0.*unknown option"):
        sweep_runs(check_sweep_spec({**SPEC, "options": {"learning_rate": 1}}))
    with pytest.raises(SupsafeError, match="update_every"):
        sweep_runs(check_sweep_spec({**SPEC, "grid": {"update_every": [0]}}))


def test_a_spec_file_that_is_not_yaml(tmp_path):
    (tmp_path / "s.yaml").write_text("maps: [lab17\n")
    with pytest.raises(SupsafeError, match="cannot read the sweep spec"):
        load_sweep_spec(tmp_path / "s.yaml")


@pytest.mark.slow
def test_a_tiny_sweep_end_to_end_and_resumed(tmp_path, monkeypatch, capsys):
    pytest.importorskip("supsafe.sim.env")
    import yaml

    from supsafe.cli.main import main

    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    spec = {**SPEC, "seeds": 1, "grid": {"update_every": [1, 2]}, "methods": {"supervisor": {"steps": 200}}}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    argv = ["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--jobs", "1", "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (first["runs"], first["ran"], first["failed"]) == (2, 2, 0)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| lab17 | supervisor | 1 | 1 |" in summary and "| lab17 | supervisor | 2 | 1 |" in summary
    spec["seeds"] = 2  # the spec grows: only the new runs run
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    assert main(argv) == 0
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (second["runs"], second["ran"], second["reused"]) == (4, 2, 2)
