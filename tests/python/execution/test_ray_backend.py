"""--backend ray on a Ray cluster started here (`ray start --head --num-cpus 2`, token
authentication, stopped after; its node has a kernel cache folder of its own): a study through
--address gives every run the figures the local backend gives, bit for bit; a sweep whose kernel
goes through Ray's object store builds it once, in the driver, and gives the local figures too;
and a driver without the cluster's token is refused. Skipped without Ray (pip install
'supsafe[ray]'; requirements-test.txt installs it)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("ray")
pytest.importorskip("supsafe.sim.env")

from supsafe.execution.ray_cluster import LocalRayCluster, can_hide_folders  # noqa: E402
from supsafe.execution.row_figures import run_figures  # noqa: E402

# A small study: one shipped map, both methods, 2 seeds; the paper kernel builds in a tenth of a second.
STUDY = ["reproduce", "sim", "--maps", "lab17", "--seeds", "2", "--baseline-steps", "300", "--supervisor-steps",
         "300", "--laps", "1", "--select-rounds", "2", "--select-laps", "2", "--kernel-profile", "paper", "--json"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = LocalRayCluster(head_cpus=2)
    c.env["SUPSAFE_CACHE_DIR"] = str(tmp_path_factory.mktemp("node-cache"))  # the node's own kernel cache
    with c:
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
    assert "kernels to the workers: cache (all 1 node(s) see the kernel cache; 1 file(s))" in remote.stderr
    a, b = _runs(tmp_path / "local"), _runs(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == 4
    for name in a:
        assert run_figures(a[name]) == run_figures(b[name]), name
        assert a[name]["execution"]["backend"] == "local" and b[name]["execution"]["backend"] == "ray"
        assert b[name]["execution"]["node"] and b[name]["execution"]["kernel_transfer"] == "cache"
    # a second call skips every finished run
    again = _supsafe([*STUDY, "--out", str(tmp_path / "ray"), "--backend", "ray", "--address", cluster.address], env)
    assert again.returncode == 0 and "4 of 4 run(s) already finished" in again.stderr


# A sweep of 4 supervised runs of one kernel.
SWEEP = {"maps": ["lab17"], "seeds": 2, "methods": {"supervisor": {"steps": 200}},
         "options": {"eval_laps": 1, "kernel_profile": "paper", "select_rounds": 0}, "grid": {"update_every": [1, 2]}}


@pytest.mark.slow
def test_through_the_object_store_a_kernel_is_built_once_and_gives_the_local_figures(cluster, tmp_path):
    driver_cache, node_cache = tmp_path / "cache", Path(cluster.env["SUPSAFE_CACHE_DIR"])
    env = {**cluster.env, "SUPSAFE_CACHE_DIR": str(driver_cache)}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(SWEEP))
    sweep = ["sweep", str(tmp_path / "s.yaml"), "--json"]
    remote = _supsafe([*sweep, "--out", str(tmp_path / "ray"), "--backend", "ray", "--address", cluster.address,
                       "--kernel-transfer", "object-store"], env)
    assert remote.returncode == 0, remote.stderr[-3000:]
    assert remote.stderr.count("kernel lab17: built in") == 1  # in the driver, before any run was sent
    assert "kernels to the workers: object-store (as asked; 1 file(s))" in remote.stderr
    (kernel,) = driver_cache.glob("*.kernel")
    assert (node_cache / kernel.name).read_bytes() == kernel.read_bytes()  # written from the object store
    worker_logs = [p.read_text(errors="replace") for p in (cluster.root / "tmp").rglob("worker-*.err")]
    assert worker_logs and not any("building the" in text for text in worker_logs)  # no run built a kernel
    local = _supsafe([*sweep, "--out", str(tmp_path / "local"), "--jobs", "2"], env)
    assert local.returncode == 0, local.stderr[-3000:]
    assert "kernel lab17: cached" in local.stderr
    a, b = _runs(tmp_path / "local"), _runs(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == 4
    for name in a:
        assert run_figures(a[name]) == run_figures(b[name]), name
        assert b[name]["execution"]["kernel_transfer"] == "object-store"
    assert sum(r["execution"]["kernel_files_written"] for r in b.values()) >= 1


@pytest.mark.slow
def test_auto_sends_the_kernel_through_the_object_store_to_a_node_that_does_not_see_the_cache(tmp_path):
    if not can_hide_folders():
        pytest.skip("hiding a folder from a node needs root, unshare and tmpfs mounts")
    driver_cache, node_cache = tmp_path / "cache", tmp_path / "node-cache"
    driver_cache.mkdir()
    blind = LocalRayCluster(head_cpus=1)
    blind.env["SUPSAFE_CACHE_DIR"] = str(node_cache)
    with blind:
        blind.add_worker(cpus=1, hidden=[driver_cache])  # a machine without the driver's filesystem there
        env = {**blind.env, "SUPSAFE_CACHE_DIR": str(driver_cache)}
        (tmp_path / "s.yaml").write_text(yaml.safe_dump(SWEEP))
        res = _supsafe(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "ray"), "--backend", "ray",
                        "--address", blind.address], env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "kernels to the workers: object-store (1 of 2 node(s) do not see the kernel cache" in res.stderr
    rows = _runs(tmp_path / "ray")
    assert len(rows) == 4 and {r["execution"]["kernel_transfer"] for r in rows.values()} == {"object-store"}
    assert len({r["execution"]["node"] for r in rows.values()}) == 2  # the blind node ran runs too
    (kernel,) = driver_cache.glob("*.kernel")
    assert (node_cache / kernel.name).read_bytes() == kernel.read_bytes()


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
