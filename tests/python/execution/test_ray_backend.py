"""--backend ray on a Ray cluster started here (`ray start --head --num-cpus 2`, token
authentication, stopped after): a study through --address gives every run the figures the local
backend gives, bit for bit; and a driver without the cluster's token is refused. Skipped without
Ray (pip install 'supsafe[ray]'; requirements-test.txt installs it)."""

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("ray")
pytest.importorskip("supsafe.sim.env")

from supsafe.execution.ray_cluster import LocalRayCluster  # noqa: E402
from supsafe.execution.row_figures import run_figures  # noqa: E402

# A small study: one shipped map, both methods, 2 seeds; the paper kernel builds in a tenth of a second.
STUDY = ["reproduce", "sim", "--maps", "lab17", "--seeds", "2", "--baseline-steps", "300", "--supervisor-steps",
         "300", "--laps", "1", "--select-rounds", "2", "--select-laps", "2", "--kernel-profile", "paper", "--json"]


@pytest.fixture(scope="module")
def cluster():
    with LocalRayCluster(head_cpus=2) as c:
        yield c


def _supsafe(args, env, timeout=300):
    return subprocess.run([sys.executable, "-m", "supsafe", *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


def _runs(out):
    return {r["name"]: r for r in json.loads((out / "results.json").read_text())["runs"]}


@pytest.mark.slow
def test_a_study_on_ray_gives_the_local_figures_run_for_run(cluster, tmp_path):
    env = {**cluster.env, "SUPSAFE_CACHE_DIR": str(tmp_path / "cache")}
    local = _supsafe([*STUDY, "--out", str(tmp_path / "local"), "--jobs", "2"], env)
    assert local.returncode == 0, local.stderr[-3000:]
    remote = _supsafe([*STUDY, "--out", str(tmp_path / "ray"), "--backend", "ray", "--address", cluster.address], env)
    assert remote.returncode == 0, remote.stderr[-3000:]
    assert f"4 run(s) on the Ray cluster at {cluster.address} (token authentication)" in remote.stderr
    a, b = _runs(tmp_path / "local"), _runs(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == 4
    for name in a:
        assert run_figures(a[name]) == run_figures(b[name]), name
        assert a[name]["execution"]["backend"] == "local" and b[name]["execution"]["backend"] == "ray"
        assert b[name]["execution"]["node"]
    # a second call skips every finished run
    again = _supsafe([*STUDY, "--out", str(tmp_path / "ray"), "--backend", "ray", "--address", cluster.address], env)
    assert again.returncode == 0 and "4 of 4 run(s) already finished" in again.stderr


def test_a_driver_without_the_token_is_refused(cluster, tmp_path):
    env = {k: v for k, v in cluster.env.items() if not k.startswith("RAY_AUTH_TOKEN")}
    env["HOME"] = str(tmp_path)  # no ~/.ray/auth_token either
    res = _supsafe([*STUDY, "--out", str(tmp_path / "s"), "--backend", "ray", "--address", cluster.address], env,
                   timeout=60)
    assert res.returncode == 2 and "no Ray token to join the cluster" in res.stderr
    env["RAY_AUTH_MODE"] = "disabled"
    res = _supsafe([*STUDY, "--out", str(tmp_path / "s"), "--backend", "ray", "--address", cluster.address], env,
                   timeout=60)
    assert res.returncode == 2 and "only with token authentication" in res.stderr
    assert os.environ.get("RAY_AUTH_MODE") in (None, "token")
