"""Overhead of --backend ray against the local process pool, on one machine: the same small study
(default: lab17, 2 seeds x 2 methods, paper kernel) run alternately on the local pool and on a Ray
cluster started here (head of --cpus CPUs, token authentication), the median wall time of each
over --repeats; every run's figures compared between the two. With --two-nodes, the study also
runs on a head of 1 CPU plus a worker node of 1 CPU (`ray start --address`) and the runs per node
are counted: a two-machine cluster simulated on this one. ``--kernel-transfer object-store`` sends
the kernel through Ray's object store instead of the shared cache (default ``auto``: the cache,
which every node here sees).

    PYTHONPATH=python:build/python python3 benchmarks/bench_ray_overhead.py --repeats 3 --two-nodes --json

The cluster's start (a few seconds) is reported apart: a cluster is started once for many sweeps.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from supsafe.execution import LocalBackend
from supsafe.execution.ray_backend import RayBackend
from supsafe.execution.ray_cluster import LocalRayCluster
from supsafe.execution.row_figures import run_figures
from supsafe.studies.sim import StudyConfig, run_study


def _study(args) -> StudyConfig:
    return StudyConfig(maps=tuple(args.maps), seeds=args.seeds, baseline_steps=args.steps, supervisor_steps=args.steps,
                       eval_laps=args.laps, select_rounds=2, select_laps=5, kernel_profile="paper", jobs=args.cpus)


def _timed(config: StudyConfig, backend, root: Path, tag: str) -> tuple[float, dict]:
    out = root / tag
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    result = run_study(config, out, log=lambda m: None, backend=backend)
    wall = time.perf_counter() - start
    if result["failed"]:
        raise SystemExit(f"{tag}: {result['failed'][0]['error']}")
    return wall, {r["name"]: r for r in result["results"]}


def _use(cluster: LocalRayCluster) -> None:
    """This driver joins ``cluster``: its token file and the nodes' PYTHONPATH."""
    os.environ.update({k: cluster.env[k] for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH", "PYTHONPATH")})


def _two_nodes(config: StudyConfig, root: Path, transfer: str) -> int:
    """The study on a head of 1 CPU and a worker node of 1 CPU; prints each run's node and figures."""
    with LocalRayCluster(head_cpus=1) as cluster:
        cluster.add_worker(cpus=1)
        _use(cluster)
        wall, rows = _timed(config, RayBackend(address=cluster.address, kernel_transfer=transfer), root, "two-nodes")
    shutil.rmtree(root, ignore_errors=True)
    print(json.dumps({"wall_s": wall, "nodes": {n: r["execution"]["node"][:8] for n, r in rows.items()},
                      "kernel_transfer": sorted({str(r["execution"].get("kernel_transfer")) for r in rows.values()}),
                      "figures": {n: run_figures(r) for n, r in rows.items()}}))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--maps", nargs="+", default=["lab17"])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=1500, help="training steps of every run")
    parser.add_argument("--laps", type=int, default=2)
    parser.add_argument("--cpus", type=int, default=2, help="local workers and the head's CPUs")
    parser.add_argument("--two-nodes", action="store_true", help="also run on a head + a worker node (1 CPU each)")
    parser.add_argument("--kernel-transfer", default="auto", choices=("auto", "cache", "object-store"),
                        help="how the kernel reaches the Ray workers (docs/scaling.md)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--two-nodes-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-ray-"))
    os.environ.setdefault("SUPSAFE_CACHE_DIR", str(root / "cache"))
    config = _study(args)
    if args.two_nodes_only:
        return _two_nodes(config, root, args.kernel_transfer)
    # The kernels built and cached (they depend on map and profile only: one short run per map is enough).
    warm_up = dataclasses.replace(config, seeds=1, baseline_steps=300, supervisor_steps=300, eval_laps=1)
    _timed(warm_up, LocalBackend(args.cpus), root, "warm-up")
    report: dict = {"study": {"maps": args.maps, "seeds": args.seeds, "steps": args.steps, "laps": args.laps,
                              "runs": 2 * args.seeds * len(args.maps)}, "cpus": args.cpus,
                    "load_before": os.getloadavg()}
    local_s, ray_s, identical = [], [], True
    t = time.perf_counter()
    with LocalRayCluster(head_cpus=args.cpus) as cluster:
        report["cluster_start_s"] = time.perf_counter() - t
        _use(cluster)
        for k in range(args.repeats):  # alternately, so that both see the same load
            wall, local_rows = _timed(config, LocalBackend(args.cpus), root, f"local{k}")
            local_s.append(wall)
            wall, ray_rows = _timed(config, RayBackend(address=cluster.address, kernel_transfer=args.kernel_transfer),
                                    root, f"ray{k}")
            ray_s.append(wall)
            identical &= all(run_figures(local_rows[n]) == run_figures(ray_rows[n]) for n in local_rows)
            print(f"repeat {k}: local {local_s[-1]:.1f} s, ray {ray_s[-1]:.1f} s", file=sys.stderr, flush=True)
    report["kernel_transfer"] = sorted({r["execution"].get("kernel_transfer") for r in ray_rows.values()
                                        if r["method"] == "supervisor"})
    report.update(local_s=local_s, ray_s=ray_s, local_median_s=statistics.median(local_s),
                  ray_median_s=statistics.median(ray_s), identical_figures=identical)
    report["overhead_pct"] = 100.0 * (report["ray_median_s"] / report["local_median_s"] - 1.0)
    if args.two_nodes:  # in a fresh driver: a Ray driver process cannot send its tasks to a second cluster
        cmd = [sys.executable, __file__, "--two-nodes-only", "--maps", *args.maps, "--seeds", str(args.seeds),
               "--steps", str(args.steps), "--laps", str(args.laps), "--kernel-transfer", args.kernel_transfer]
        done = subprocess.run(cmd, check=True, capture_output=True, text=True)
        two = json.loads(done.stdout.strip().splitlines()[-1])
        per_node = Counter(two["nodes"].values())
        report["two_nodes"] = {"wall_s": two["wall_s"], "runs_per_node": dict(per_node), "nodes": len(per_node),
                               "kernel_transfer": two["kernel_transfer"],
                               "identical_figures": all(two["figures"][n] == run_figures(local_rows[n])
                                                        for n in two["figures"])}
    report["load_after"] = os.getloadavg()
    shutil.rmtree(root, ignore_errors=True)
    if args.json:
        print(json.dumps(report))
    else:
        print(f"local median {report['local_median_s']:.1f} s, ray median {report['ray_median_s']:.1f} s: "
              f"overhead {report['overhead_pct']:+.1f} %; identical figures: {identical}")
        if "two_nodes" in report:
            print(f"two nodes: runs per node {report['two_nodes']['runs_per_node']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
