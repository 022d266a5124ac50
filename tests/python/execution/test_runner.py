"""The execution layer without Ray: rows in results.json, resume, --force, failed runs, the local
pool, the output-folder rule, the Ray token rule, and the sweep spec."""

import json

import pytest

from supsafe.errors import SupsafeError
from supsafe.execution import LocalBackend, ResultsFile, RunSpec, make_backend, run_all
from supsafe.execution.ray_backend import require_token_auth
from supsafe.execution.resumable_dir import prepare_resumable_dir

TASK = "execution.fake_tasks:write_square"


def _specs(tmp_path, xs, **extra):
    return [RunSpec(f"r{x}", TASK, {"x": x, "counter": str(tmp_path / "calls.txt"), **extra}, cost=x) for x in xs]


def _run(tmp_path, specs, backend=None, **kw):
    lines = []
    report = run_all(specs, lambda s: tmp_path / "runs" / s.name, backend or LocalBackend(1),
                     ResultsFile(tmp_path / "results.json"), {"config": {"k": 1}}, log=lines.append, **kw)
    return report, lines


def _calls(tmp_path):
    path = tmp_path / "calls.txt"
    return sorted(int(x) for x in path.read_text().split()) if path.exists() else []


def test_each_run_is_a_row_and_a_rerun_skips_the_finished_ones(tmp_path):
    report, lines = _run(tmp_path, _specs(tmp_path, [1, 2, 3]))
    assert report.ran == 3 and report.reused == 0 and not report.failed
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["config"] == {"k": 1} and [r["name"] for r in doc["runs"]] == ["r1", "r2", "r3"]
    assert all(r["spec_digest"] and r["execution"]["backend"] == "local" for r in doc["runs"])
    assert sum(line.startswith("[") for line in lines) == 3  # a progress line per finished run
    assert (tmp_path / "runs" / "r2" / "square.json").is_file()

    report, lines = _run(tmp_path, _specs(tmp_path, [1, 2, 3, 4]))
    assert report.ran == 1 and report.reused == 3 and _calls(tmp_path) == [1, 2, 3, 4]
    assert any("3 of 4 run(s) already finished" in line for line in lines)
    _run(tmp_path, _specs(tmp_path, [1, 2, 3, 4]), force=True)
    assert _calls(tmp_path) == [1, 1, 2, 2, 3, 3, 4, 4]


def test_a_changed_run_or_a_missing_directory_is_run_again(tmp_path):
    _run(tmp_path, _specs(tmp_path, [1, 2]))
    (tmp_path / "runs" / "r1" / "square.json").unlink()
    (tmp_path / "runs" / "r1").rmdir()
    changed = [RunSpec("r2", TASK, {"x": 2, "counter": str(tmp_path / "calls.txt"), "other": True})]
    report, _ = _run(tmp_path, _specs(tmp_path, [1]) + changed)
    assert report.ran == 2 and _calls(tmp_path) == [1, 1, 2, 2]


def test_a_failed_run_is_reported_and_the_others_go_on(tmp_path):
    specs = _specs(tmp_path, [1, 3]) + [RunSpec("r2", TASK, {"x": 2, "fail": True})]
    report, lines = _run(tmp_path, specs)
    assert [r["name"] for r in report.runs] == ["r1", "r3"]
    assert report.failed[0]["name"] == "r2" and "ValueError: run 2 was told to fail" in report.failed[0]["error"]
    assert any("r2: FAILED: ValueError: run 2 was told to fail" in line for line in lines)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert [r["name"] for r in doc["runs"]] == ["r1", "r3"] and doc["failed"][0]["name"] == "r2"
    fixed = _specs(tmp_path, [1, 3]) + [RunSpec("r2", TASK, {"x": 2})]
    report, _ = _run(tmp_path, fixed)  # a rerun tries the failed one again, and only that one
    assert report.ran == 1 and not report.failed and len(report.runs) == 3


def test_the_local_pool_gives_the_rows_of_one_process(tmp_path):
    pooled, _ = _run(tmp_path / "a", _specs(tmp_path / "a", [1, 2, 3]), LocalBackend(2))
    alone, _ = _run(tmp_path / "b", _specs(tmp_path / "b", [1, 2, 3]), LocalBackend(1))
    assert _figures(pooled.runs) == _figures(alone.runs)
    assert {r["execution"]["pid"] for r in pooled.runs} != {r["execution"]["pid"] for r in alone.runs}


def _figures(rows):
    """The rows less where they ran and the digest (the counter file's path differs)."""
    return [{k: v for k, v in r.items() if k not in ("execution", "spec_digest")} for r in rows]


def test_run_names_are_unique(tmp_path):
    with pytest.raises(SupsafeError, match="unique"):
        _run(tmp_path, _specs(tmp_path, [1, 1]))


def test_a_folder_of_another_config_is_not_resumed(tmp_path):
    out = tmp_path / "study"
    prepare_resumable_dir(out, ("runs", "results.json"), force=False, kind="study")
    ResultsFile(out / "results.json").write({"config": {"seeds": 2, "jobs": 4}, "runs": []})
    assert prepare_resumable_dir(out, ("runs", "results.json"), force=False, kind="study",
                                 same={"config": {"seeds": 2, "jobs": 1}}, ignore=("jobs",)) == out
    with pytest.raises(SupsafeError, match="exists and holds a study of another config"):
        prepare_resumable_dir(out, ("runs", "results.json"), force=False, kind="study", same={"config": {"seeds": 3}})
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "mine.txt").write_text("x")
    with pytest.raises(SupsafeError, match="exists"):
        prepare_resumable_dir(tmp_path / "other", ("runs",), force=False, kind="study")


def test_backends_by_name():
    assert make_backend("local", jobs=3).describe() == "on 3 local worker process(es)"
    with pytest.raises(SupsafeError, match="--address is for --backend ray"):
        make_backend("local", address="127.0.0.1:6379")
    with pytest.raises(SupsafeError, match="unknown backend"):
        make_backend("slurm")


def test_ray_runs_only_with_token_authentication(monkeypatch, tmp_path):
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    with pytest.raises(SupsafeError, match="only with token authentication"):
        require_token_auth(None)
    monkeypatch.delenv("RAY_AUTH_MODE")
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(tmp_path / "missing"))
    with pytest.raises(SupsafeError, match="no Ray token to join the cluster at 10.0.0.1:6379"):
        require_token_auth("10.0.0.1:6379")
    import os

    assert os.environ["RAY_AUTH_MODE"] == "token"  # set for this process and what it starts
    (tmp_path / "missing").write_text("t")
    require_token_auth("10.0.0.1:6379")
