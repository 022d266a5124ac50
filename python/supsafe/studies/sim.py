"""The paper's simulation study (``supsafe reproduce sim``): maps × seeds × methods, trained in
parallel worker processes (one torch thread each), each agent tested with the supervisor removed,
then figures and a markdown report with the tables beside the paper's values.

Agent selection (the protocol of :mod:`supsafe.rl.training`) runs for both methods alike:
``select_rounds`` rounds over each run, where the online and the target actor each drive
``select_laps`` validation laps of ``select_lap_fraction`` of the track (the supervised method with
the supervisor on, the baseline without it), and the best-ranked candidate is the run's agent. The
test laps then test the selected agent and, for comparison, the agent trained last
(``eval_last.json``); the report gives both.

Layout of the output directory::

    runs/<map>-<method>-s<seed>/   a training run directory (config, log, agent, eval.json,
                                   eval_last.json, ...)
    figures/*.png                  training rewards, lap metrics, steering, trajectories
    results.json                   every run's training summary and test metrics
    report.md                      the report
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SupsafeError
from ..execution.backend import Backend
from ..execution.local_backend import LocalBackend
from ..execution.results_file import ResultsFile
from ..execution.resumable_dir import prepare_resumable_dir
from ..execution.run_spec import RunSpec
from ..execution.runner import run_all
from ..execution.train_task import TRAIN_AND_TEST, prepare_kernels
from ..rl.train_config import DEFAULT_SELECT_ROUNDS, LOG_FORMATS, SUPERVISED_UPDATE_EVERY
from ..validation import non_negative_int, positive_int
from .tables import format_stats, value_stats

__all__ = ["PAPER_MAPS", "PAPER_RESULTS", "StudyConfig", "shared_maps_dir", "run_study"]

PAPER_MAPS = ("aut", "esp", "gbr", "mco")

#: What the paper reports for the simulation study (as given in the design brief). Only these are
#: quoted as numbers; the rest of the paper's claims are qualitative.
PAPER_RESULTS: dict[str, Any] = {
    "success_rate": {("mco", "supervisor"): 0.95, ("mco", "baseline"): 0.70},
    "mean_lap_time_s": {"aut": 46.7, "esp": 116.4, "gbr": 100.2, "mco": 86.6},
    "claims": [
        "supervised agents reach about 0 intervention reward after about 4k steps",
        "supervised agents have lower normalised lap times than the baseline on all maps",
        "supervised agents have higher success rates (MCO: 95 % vs 70 %)",
        "no crash during supervised training",
    ],
}


#: What a study directory holds (all that ``--force`` may delete).
STUDY_DIR_ENTRIES = ("runs", "figures", "results.json", "report.md")


@dataclass
class StudyConfig:
    """What the study runs."""

    maps: tuple = PAPER_MAPS
    """Map names under the shared maps directory (or shipped map names)."""
    seeds: int = 3
    """Seeds per map and method (0, 1, ...)."""
    baseline_steps: int = 40_000
    """Training steps of each baseline agent (the paper: 40k)."""
    supervisor_steps: int = 6_000
    """Training steps of each supervised agent (the paper: 6k)."""
    eval_laps: int = 20
    """Test laps per agent, supervisor removed (the paper: 20)."""
    jobs: int | None = None
    """Worker processes (default: the CPU count)."""
    kernel_profile: str = "robust"
    """Kernel profile of the supervisor."""
    schedule: str = "every_step"
    """Update schedule of every run."""
    shared_dir: str | None = None
    """Directory holding ``maps/`` (default ``<repo>/../shared``)."""
    supervisor_update_every: int = SUPERVISED_UPDATE_EVERY
    """Supervised runs: one TD3 update every this many steps. The paper gives no ratio for
    simulation; measured over 4 maps x 8 seeds, 1 per step left 4.2 interventions in the last 1k
    steps of 6k (1 per 2 steps: 1.7, 1 per 4: 0.9; 2 per step: 6.5): the fewer updates, the less
    the actor changes between steps and the fewer states it forgets how to keep."""
    baseline_update_every: int = 1
    """Baseline runs: one TD3 update per step (its best measured: 1 per 4 steps lowered its
    selected agents' mean success over the 4 maps from 88 % to 80 %)."""
    exploration_noise_final: float | None = None
    """Both methods: the exploration noise's std falls linearly from the paper's 0.1 to this value
    over each run; None (default): the paper's constant 0.1 (a fall to 0 did not change the late
    intervention rate measurably: 3.7 vs 4.2 per 1k steps over 32 runs)."""
    select_rounds: int = DEFAULT_SELECT_ROUNDS
    """Agent-selection rounds over each run, both methods (0: the agent trained last is tested)."""
    select_laps: int = 20
    """Validation laps per candidate and round."""
    select_lap_fraction: float = 0.25
    """Length of a validation lap as a fraction of the centerline."""
    log_format: str = "csv"
    """Each run's per-step log: csv, jsonl, or mcap (the run directory becomes a ROS 2 bag)."""
    quick: bool = False
    """Marks the reduced version (:meth:`quick_version`)."""

    @classmethod
    def quick_version(cls, **overrides) -> StudyConfig:
        """A few-minute version of the same pipeline: every map, 2 seeds, short training, 5 laps."""
        values: dict[str, Any] = dict(seeds=2, baseline_steps=4000, supervisor_steps=2000, eval_laps=5, quick=True)
        values.update(overrides)
        return cls(**values)

    def validate(self) -> StudyConfig:
        if not self.maps:
            raise SupsafeError("the study needs at least one map")
        for name in ("seeds", "baseline_steps", "supervisor_steps", "eval_laps", "select_laps",
                     "supervisor_update_every", "baseline_update_every"):
            positive_int(name, getattr(self, name))
        non_negative_int("select_rounds", self.select_rounds)
        if self.jobs is not None:
            positive_int("jobs", self.jobs)
        if self.log_format not in LOG_FORMATS:
            raise SupsafeError(f"unknown log format '{self.log_format}' (expected one of: {', '.join(LOG_FORMATS)})")
        return self


def shared_maps_dir(shared_dir: str | None = None) -> Path:
    """``<shared>/maps``: from ``shared_dir``, ``$SUPSAFE_SHARED_DIR`` or ``<repo>/../shared``."""
    if shared_dir is None:
        shared_dir = os.environ.get("SUPSAFE_SHARED_DIR")
    if shared_dir is not None:
        shared = Path(shared_dir)
    else:
        repo = Path(__file__).resolve().parents[3]
        shared = repo.parent / "shared"
    maps = shared / "maps"
    if not maps.is_dir():
        raise SupsafeError(
            f"the paper's maps are not available: {maps} does not exist (the study reads aut/esp/gbr/mco from "
            "<repo>/../shared/maps; set SUPSAFE_SHARED_DIR or --shared to the directory holding maps/)"
        )
    return maps


def _map_path(name: str, maps_dir: Path | None) -> str:
    from ..track.maps import shipped_maps

    if maps_dir is not None:
        candidate = maps_dir / name / f"{name}.yaml"
        if candidate.is_file():
            return str(candidate)
    if name in shipped_maps():
        return name
    where = f" in {maps_dir}" if maps_dir is not None else ""
    shipped = ", ".join(sorted(shipped_maps()))
    raise SupsafeError(f"unknown map '{name}': not found{where} and not a shipped map ({shipped})")


# ---------------------------------------------------------------------------------------------
# the runs (each trained and tested by execution.train_task in a worker)


def _run_specs(config: StudyConfig, maps_dir: Path | None) -> list[RunSpec]:
    from ..rl.td3 import TD3Config
    from ..rl.training import TrainConfig, select_every

    specs = []
    for name in config.maps:
        path = _map_path(name, maps_dir)
        for method, steps, every in (("baseline", config.baseline_steps, config.baseline_update_every),
                                     ("supervisor", config.supervisor_steps, config.supervisor_update_every)):
            for seed in range(config.seeds):
                run = f"{name}-{method}-s{seed}"
                tc = TrainConfig(
                    map=path, method=method, steps=steps, seed=seed, out_dir=None,  # the worker names it
                    td3=TD3Config(torch_threads=1, buffer_size=max(steps, 1)), schedule=config.schedule,
                    kernel_profile=config.kernel_profile, eval_laps=config.eval_laps,
                    checkpoint_every=max(steps // 4, 1000), progress=False, tensorboard=False,
                    select_every=select_every(steps, config.select_rounds), select_laps=config.select_laps,
                    select_lap_fraction=config.select_lap_fraction,
                    exploration_noise_final=config.exploration_noise_final,
                    update_every=every if config.schedule == "every_step" else 1,
                    log_format=config.log_format,
                )
                specs.append(RunSpec(run, TRAIN_AND_TEST, {"name": run, "map": name, "config": tc.to_dict()},
                                     cost=steps))  # longest first: the workers finish together
    return specs


# ---------------------------------------------------------------------------------------------
# the study


def run_study(config: StudyConfig, out, *, force: bool = False, log=print, backend: Backend | None = None) -> dict:
    """Run the study into ``out``; returns ``{"report": path, "results": [...], "wall_s": ...}``.

    ``backend`` (:func:`supsafe.execution.make_backend`; default: a local pool of ``config.jobs``
    processes) runs the training runs. A folder holding the ``results.json`` of an earlier call with
    the same config is resumed: its finished runs are kept (``force`` starts again). A failed run is reported and left
    out of ``results`` (and of ``results.json``'s ``runs``; it is listed under ``failed``)."""
    config.validate()
    header = {"config": _config_dict(config)}
    out = prepare_resumable_dir(out, STUDY_DIR_ENTRIES, force=force, kind="study", same=header,
                                ignore=("jobs",))  # how many workers ran it changes no run
    needs_shared = any(not _is_shipped(m) for m in config.maps)
    maps_dir = shared_maps_dir(config.shared_dir) if needs_shared else None
    started = time.perf_counter()

    specs = _run_specs(config, maps_dir)
    # Kernels first, in this process with every core, so workers only load them from the cache.
    kernels = prepare_kernels([s.payload for s in specs], log)
    backend = backend if backend is not None else LocalBackend(config.jobs)
    results_file = ResultsFile(out / "results.json")
    done = run_all(specs, lambda s: out / "runs" / s.name, backend, results_file, header, force=force, log=log,
                   describe=_describe_run, kernels=kernels)
    results = sorted(done.runs, key=lambda r: (r["map"], r["method"], r["seed"]))
    wall = time.perf_counter() - started
    results_file.write({**header, "wall_s": wall, "runs": results, "failed": done.failed})
    if not results:
        raise SupsafeError(f"every run of the study failed (see {results_file.path}): {done.failed[0]['error']}")
    figures = make_figures(results, out / "figures", maps_dir)
    report = write_report(config, results, figures, out / "report.md", wall, failed=done.failed,
                          ran=None if backend.name == "local" else backend.describe())
    return {"report": report, "results": results, "wall_s": wall, "figures": figures, "failed": done.failed}


def _is_shipped(name: str) -> bool:
    from ..track.maps import shipped_maps

    return name in shipped_maps() and name not in PAPER_MAPS


def _describe_run(res: dict) -> str:
    e, t = res["eval"], res["train"]
    last = res.get("eval_last") or e
    sel = t.get("selection") or {}
    picked = (f" (selected {sel['actor']} actor at step {sel['step']}; last agent {last['success_rate']:.0%})"
              if sel.get("step") else "")
    return (f"{t['steps']} steps in {t['wall_s']:.0f} s, {t['training_crashes']} crashes, "
            f"{t['interventions']} interventions; test success {e['success_rate']:.0%}{picked}")


def _config_dict(config: StudyConfig) -> dict:
    """The config as results.json keeps it."""
    from dataclasses import asdict

    d = asdict(config)
    d["maps"] = list(config.maps)
    return d


# ---------------------------------------------------------------------------------------------
# figures and report


def make_figures(results: Sequence[dict], fig_dir: Path, maps_dir: Path | None = None) -> dict:
    """The study's figures; returns name -> path."""
    from ..rl.evaluation import load_laps
    from ..rl.training import read_log
    from ..track.maps import load_map
    from .plots import (
        plot_interventions,
        plot_kernel_along_track,
        plot_lap_metrics,
        plot_steering,
        plot_training_rewards,
        plot_trajectories,
    )

    fig_dir = Path(fig_dir)
    logs = {r["name"]: read_log(r["run_dir"]) for r in results}
    runs = [{"map": r["map"], "method": r["method"], "seed": r["seed"], "reward": logs[r["name"]]["reward"]}
            for r in results]
    figures = {"training_rewards": plot_training_rewards(runs, fig_dir / "training_rewards.png")}
    lap_rows = [{"map": r["map"], "method": r["method"], **r["eval"]} for r in results]
    figures["lap_metrics"] = plot_lap_metrics(lap_rows, fig_dir / "lap_metrics.png",
                                              paper=PAPER_RESULTS["success_rate"])
    sup = [r for r in results if r["method"] == "supervisor"]
    if sup:
        first = sup[0]
        figures["steering"] = plot_steering(logs[first["name"]], fig_dir / f"steering_{first['map']}.png")
    for name in sorted({r["map"] for r in results}):
        track_map = load_map(_map_path(name, maps_dir), require_centerline=True)
        trajectories, crashes = {}, {}
        for method in ("baseline", "supervisor"):
            group = [r for r in results if r["map"] == name and r["method"] == method and r["seed"] == 0]
            if not group:
                continue
            laps = load_laps(Path(group[0]["run_dir"]) / "eval_laps.npz")
            trajectories[method] = laps["paths"]
            crashes[method] = [p[-1] for p, c in zip(laps["paths"], laps["crashed"]) if c]
        figures[f"trajectories_{name}"] = plot_trajectories(
            track_map, trajectories, fig_dir / f"trajectories_{name}.png", crashes=crashes
        )
        supervised = [r for r in results if r["map"] == name and r["method"] == "supervisor"]
        if supervised:  # where on the track: the interventions of every seed, the kernel at the track direction
            figures[f"interventions_{name}"] = plot_interventions(
                track_map, [logs[r["name"]] for r in supervised], fig_dir / f"interventions_{name}.png",
                title=f"{name.upper()}, {len(supervised)} seed(s): interventions")
            figures[f"kernel_along_track_{name}"] = plot_kernel_along_track(
                _run_kernel(track_map, supervised[0]["run_dir"]), track_map,
                fig_dir / f"kernel_along_track_{name}.png")
    return figures


def _run_kernel(track_map, run_dir: str):
    """The kernel a training run supervised with (its config's profile, from the kernel cache)."""
    from ..rl.run_dir import load_run_config
    from ..safety.kernel_cache import get_kernel

    config = load_run_config(run_dir)
    kernel, _ = get_kernel(track_map, profile=config.kernel_profile, cache_dir=config.kernel_cache_dir)
    return kernel


def _intervention_place_rows(results: Sequence[dict], maps: Sequence[str]) -> list:
    """The report's table of where along the track and when in training the supervised runs' interventions were."""
    from ..rl.run_dir import load_run_config
    from ..rl.training import read_log
    from ..track.maps import load_map
    from .intervention_places import intervention_places

    rows = []
    for name in maps:
        supervised = [r for r in results if r["map"] == name and r["method"] == "supervisor"]
        if not supervised:
            continue
        config = load_run_config(supervised[0]["run_dir"])
        track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
        assert track_map.centerline is not None  # require_centerline: load_map raised otherwise
        places = intervention_places([read_log(r["run_dir"]) for r in supervised], track_map.centerline)
        n_early = int(places.early.sum())
        busiest = places.busiest()
        where = "—" if busiest is None else (f"{busiest['count']} around s = {busiest['s']:.1f} m "
                                              f"(x {busiest['x']:.1f}, y {busiest['y']:.1f})")
        rows.append(f"| {name.upper()} | {len(supervised)} | {places.count} | {n_early} | {places.count - n_early} | "
                    f"{where} |")
    return rows


def _late_intervention_reward(run_dir: str, last: int = 1000) -> float:
    """Mean reward per 20 steps over the last ``last`` steps (supervised: -interventions/20 steps)."""
    from ..rl.training import read_log

    r = read_log(run_dir)["reward"]
    tail = r[-last:] if len(r) >= last else r
    return float(tail.sum() / max(len(tail), 1) * 20.0)


def _selected(group: Sequence[dict]) -> str:
    picks = []
    for r in group:
        sel = r["train"].get("selection")
        picks.append("last" if not sel or sel.get("step") is None else f"{sel['step']} {sel['actor']}")
    return ", ".join(picks)


def write_report(config: StudyConfig, results: Sequence[dict], figures: dict, path: Path, wall_s: float,
                 failed: Sequence[dict] = (), ran: str | None = None) -> Path:
    """The study's markdown report (``failed``: the runs that failed, left out of every figure;
    ``ran``: where the runs ran, e.g. ``"on the Ray cluster at ..."``)."""
    maps = sorted({r["map"] for r in results})
    lines = [
        f"# supsafe simulation study{' (quick version)' if config.quick else ''}",
        "",
        f"Maps {', '.join(m.upper() for m in maps)}; {config.seeds} seed(s); baseline {config.baseline_steps} steps, "
        f"supervised {config.supervisor_steps} steps; {config.eval_laps} test laps per agent with the supervisor "
        f"removed; kernel profile `{config.kernel_profile}`; schedule `{config.schedule}`. Wall time {wall_s:.0f} s "
        f"({wall_s / 60:.1f} min) {ran or f'with {config.jobs or os.cpu_count()} worker(s)'}.",
        "",
        (f"Agent selection, both methods: {config.select_rounds} rounds per run; in each, the online and the target "
         f"actor drive {config.select_laps} validation laps of {config.select_lap_fraction:g} of the track from starts "
         "drawn from the seed (supervised runs with the "
         "supervisor on, counting laps driven without an intervention; the baseline without it, counting completed "
         "laps), and the best-ranked candidate is tested. The agent trained last is tested too (last table)."
         if config.select_rounds else "No agent selection: the agent trained last is tested."),
        "",
        f"TD3 updates: one every {config.supervisor_update_every} step(s) in supervised runs, one every "
        f"{config.baseline_update_every} step(s) in baseline runs (the paper's hyperparameters otherwise).",
        "",
        ("Exploration noise: constant N(0, 0.1) (the paper)." if config.exploration_noise_final is None else
         f"Exploration noise, both methods: std from the paper's 0.1 at the first step linearly down to "
         f"{config.exploration_noise_final:g} at the last."),
        "",
        "Values are `mean [min, max]` over seeds.",
        "",
    ]
    if failed:
        lines += [f"**{len(failed)} run(s) failed** and are left out of every table and figure:", ""]
        lines += [f"- `{f['name']}`: {f['error']}" for f in failed] + [""]
    lines += [
        "## Training",
        "",
        "| map | method | steps | crashes during training | interventions "
        "| intervention reward / 20 steps, last 1k steps | selected (step, actor) per seed |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in maps:
        for method in ("baseline", "supervisor"):
            group = [r for r in results if r["map"] == name and r["method"] == method]
            if not group:
                continue
            crashes = [r["train"]["training_crashes"] for r in group]
            inter = [r["train"]["interventions"] for r in group]
            late = (value_stats([_late_intervention_reward(r["run_dir"]) for r in group])
                    if method == "supervisor" else None)
            lines.append(
                f"| {name.upper()} | {method} | {group[0]['train']['steps']} | {sum(crashes)} (per seed {crashes}) | "
                f"{'—' if method == 'baseline' else format_stats(value_stats(inter), '.0f')} | "
                f"{'—' if late is None else format_stats(late, '.3f')} | {_selected(group)} |"
            )
    lines += [
        "",
        "## Test laps (supervisor removed)",
        "",
        "| map | method | success rate | paper success | normalised lap time | lap time [s] | distance [m] "
        "| mean abs steering [rad] | total curvature [1/m] | crashes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    checks = []
    for name in maps:
        per_method = {}
        for method in ("baseline", "supervisor"):
            group = [r for r in results if r["map"] == name and r["method"] == method]
            if not group:
                continue
            ev = [r["eval"] for r in group]
            sr = value_stats([e["success_rate"] for e in ev])
            per_method[method] = sr
            paper = PAPER_RESULTS["success_rate"].get((name, method))
            lines.append(
                f"| {name.upper()} | {method} | {format_stats(sr, pct=True)} | "
                f"{'—' if paper is None else f'{paper:.0%}'} | "
                f"{format_stats(value_stats([e['normalised_lap_time'] for e in ev]), '.3f')} | "
                f"{format_stats(value_stats([e['lap_time_s'] for e in ev]), '.1f')} | "
                f"{format_stats(value_stats([e['distance_m'] for e in ev]), '.1f')} | "
                f"{format_stats(value_stats([e['mean_abs_steering'] for e in ev]), '.3f')} | "
                f"{format_stats(value_stats([e['total_curvature'] for e in ev]), '.0f')} | "
                f"{sum(e['crashes'] for e in ev)} |"
            )
        supervised, baseline = per_method.get("supervisor"), per_method.get("baseline")
        if supervised and baseline:
            checks.append((name, supervised[0], baseline[0]))
    sup_crashes = sum(r["train"]["training_crashes"] for r in results if r["method"] == "supervisor")
    n_sup = sum(1 for r in results if r["method"] == "supervisor")
    lines += [
        "",
        "Paper's mean lap times used to normalise: "
        + ", ".join(f"{k.upper()} {v} s" for k, v in PAPER_RESULTS["mean_lap_time_s"].items()) + ".",
        "",
        "## Against the paper's claims",
        "",
        f"- Crashes during supervised training: **{sup_crashes}** over {n_sup} run(s) (paper: none).",
    ]
    for name, s, b in checks:
        paper = PAPER_RESULTS["success_rate"].get((name, "supervisor"))
        verdict = "≥" if s >= b else "<"
        extra = "" if paper is None else f"; paper {paper:.0%}: {'reached' if s >= paper else 'not reached'}"
        lines.append(f"- {name.upper()}: supervised success {s:.0%} {verdict} baseline {b:.0%}{extra}.")
    if config.select_rounds and any(r.get("eval_last") for r in results):
        lines += [
            "",
            "## Test laps of the agents trained last (no selection)",
            "",
            "| map | method | success rate | normalised lap time | mean abs steering [rad] | crashes |",
            "|---|---|---|---|---|---|",
        ]
        for name in maps:
            for method in ("baseline", "supervisor"):
                ev = [r["eval_last"] for r in results
                      if r["map"] == name and r["method"] == method and r.get("eval_last")]
                if not ev:
                    continue
                lines.append(
                    f"| {name.upper()} | {method} | "
                    f"{format_stats(value_stats([e['success_rate'] for e in ev]), pct=True)} | "
                    f"{format_stats(value_stats([e['normalised_lap_time'] for e in ev]), '.3f')} | "
                    f"{format_stats(value_stats([e['mean_abs_steering'] for e in ev]), '.3f')} | "
                    f"{sum(e['crashes'] for e in ev)} |"
                )
    place_rows = _intervention_place_rows(results, maps)
    if place_rows:
        lines += [
            "",
            "## Where the supervised runs' interventions were",
            "",
            "Summed over seeds; early: the first half of each run's steps; the busiest metre of the centerline "
            "(arc length s from its first point). The figures `interventions_MAP` show them on the map and "
            "`kernel_along_track_MAP` the kernel at the track direction.",
            "",
            "| map | seeds | interventions | early | late | busiest metre |",
            "|---|---|---|---|---|---|",
            *place_rows,
        ]
    lines += ["", "The paper's qualitative claims:", ""] + [f"- {c}" for c in PAPER_RESULTS["claims"]]
    lines += ["", "## Figures", ""]
    for key, fig in figures.items():
        lines.append(f"![{key}]({Path(fig).relative_to(path.parent).as_posix()})")
        lines.append("")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
