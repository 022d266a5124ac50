"""The speed study (``supsafe reproduce speed``, issue 12 item 6): maps × seeds × three methods,

* ``supervised_2ms`` — the paper's method: steering only at the constant 2 m/s, the paper's reward
  (-1 at an intervention), the robust constant-speed kernel chosen for the map;
* ``supervised_speed`` — the agent chooses its speed too, up to the speed kernel's top
  (``max_speed``), supervised over the kernel with (steering, speed) modes;
* ``baseline_speed`` — the conventional baseline choosing its speed up to the same top, no supervisor.

The supervised reward of a speed-choosing agent: the paper's -1 at an intervention alone rewards
nothing for speed (standing still never intervenes), so ``supervised_speed`` adds a progress term
and a time term on steps without an intervention (``progress_reward`` = 2 per metre along the
centerline, minus ``step_cost`` = 0.005 a step; :mod:`supsafe.rl.progress_reward`); a step with an
intervention keeps the -1 alone. The paper's constant-speed method keeps
its reward. Every agent is tested with the supervisor removed (lap time, success, mean and top speed).

Each run goes through the execution layer (:mod:`supsafe.execution`): kernels are built once per map
in the driver (the constant-speed one and the speed one), the runs go to the backend, each run is a
row of ``DIR/results.json`` as soon as it ends, and a second call on the same folder resumes.

Layout of the output directory::

    runs/<map>-<method>-s<seed>/   a training run directory (config, log, agent, eval.json, ...)
    figures/*.png                  paths coloured by speed, lap-time bars, interventions over training
    results.json                   one row per run (its ``options.method`` is the study's method)
    report.md                      the report
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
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
from ..rl.train_config import SUPERVISED_UPDATE_EVERY
from ..validation import non_negative_int, positive_int
from .sim import PAPER_MAPS, shared_maps_dir
from .tables import format_stats, value_stats

__all__ = ["SPEED_METHODS", "SpeedStudyConfig", "run_speed_study", "make_speed_figures", "study_method"]

#: The study's methods, in the order of every table and figure.
SPEED_METHODS = ("supervised_2ms", "supervised_speed", "baseline_speed")
METHOD_LABELS = {
    "supervised_2ms": "supervised, constant 2 m/s (paper)",
    "supervised_speed": "supervised, chooses speed",
    "baseline_speed": "baseline, chooses speed",
}
#: What a study directory holds (all that ``--force`` may delete).
STUDY_DIR_ENTRIES = ("runs", "figures", "results.json", "report.md")


@dataclass
class SpeedStudyConfig:
    """What the speed study runs. The speed kernel's parameters are the study's choice per mode
    (measured on this 2-core machine, docs/results.md): the coarsest measured grid and steering levels
    whose live speed kernel is non-empty and covers the centerline."""

    maps: tuple = PAPER_MAPS
    """Map names under the shared maps directory, or shipped map names."""
    methods: tuple = SPEED_METHODS
    """The methods to run, a subset of :data:`SPEED_METHODS` (to try a reward on ``supervised_speed`` alone:
    a run's result does not depend on the other methods')."""
    seeds: int = 3
    supervisor_steps: int = 20_000
    """Training steps of each supervised agent (both supervised methods): the baseline's budget. At 6000 the
    speed-choosing agents completed 33-100 % of their test laps per track, at 20,000 every one of them
    (12 of 12 seeds; docs/results.md, the speed study)."""
    baseline_steps: int = 20_000
    """Training steps of each baseline agent."""
    eval_laps: int = 10
    """Test laps per agent, supervisor removed."""
    max_speed: float = 6.0
    """Top speed of the speed kernel and of every speed-choosing agent [m/s]: the authors' follow-up work's
    top, and high enough for the issue's target (a lap in 0.55 × the constant 2 m/s agents' time needs a
    mean of 3.6 m/s). On this 2-core machine the whole study takes 4.9 min at this top with its kernels
    cached (4.3 GB peak), and building them about 16 min more (11.6 GB peak: GBR's speed kernel needs
    :data:`FINER_HEADINGS` heading bins, 395 s; the other three 74-114 s; docs/results.md)."""
    speeds: int | None = None
    """Speed levels of the speed kernel (None: one per 0.5 m/s)."""
    kernel_cells_per_metre: float = 30.0
    """The speed kernel's grid: a live speed kernel needs a fine one (AUT to 3 m/s is empty at 20 cells/m
    and 5 steering levels, non-empty at 30 and 7, 2.9 GB); the robust profile's 40 cells/m and 9 levels
    would take about 6-7 GB per paper track (scaled, not measured)."""
    kernel_modes: int = 7
    """The speed kernel's steering levels per speed."""
    mu: float | None = None
    """Floor friction the speed kernel assumes (None: the vehicle model's)."""
    constant_kernel_profile: str = "robust"
    """Kernel profile of ``supervised_2ms`` (robust: the sound kernel chosen for the map; the tests use
    ``paper``, which builds in a tenth of a second)."""
    progress_reward: float = 2.0
    """``supervised_speed``'s progress term weight (:attr:`~supsafe.rl.train_config.TrainConfig.progress_reward`):
    2 per metre. Chosen on lab17 and lab65 at the quick settings over 1 per lap (the first choice: half the
    constant-speed agents' speed, one agent of three standing still per map), 1 per metre, and 1 per metre
    with the step cost (docs/results.md, the speed study)."""
    progress_reward_unit: str = "metre"
    """What the weight pays for: ``"lap"`` or ``"metre"``
    (:attr:`~supsafe.rl.train_config.TrainConfig.progress_reward_unit`). Per metre, the term does not shrink
    with the lap's length (per lap, 0.1 m/s more earned 0.0002 a step on lab65)."""
    step_cost: float = 0.005
    """``supervised_speed``'s cost per step without an intervention
    (:attr:`~supsafe.rl.train_config.TrainConfig.step_cost`): standing still costs, and the cost of standing for
    ever, 0.005 / (1 - 0.99) = 0.5, stays below the -1 of an intervention."""
    supervisor_update_every: int = SUPERVISED_UPDATE_EVERY
    """Supervised runs: one TD3 update every this many steps (as the simulation study)."""
    select_rounds: int = 6
    """Agent-selection rounds per run (0: the agent trained last is tested)."""
    select_laps: int = 10
    jobs: int | None = None
    """Worker processes (default: the CPU count)."""
    shared_dir: str | None = None
    """Directory holding ``maps/`` (default ``<repo>/../shared``)."""
    quick: bool = False

    @classmethod
    def quick_version(cls, **overrides) -> SpeedStudyConfig:
        """The same pipeline on the two shipped lab maps with a 2 m/s-top speed kernel and short training.
        Its speed kernel has the robust profile's grid (40 cells/m, 9 steering levels): a live speed
        kernel (the default) at 20 cells/m and 5 levels is empty on lab17 (docs/results.md)."""
        values: dict[str, Any] = dict(maps=("lab17", "lab65"), seeds=3, supervisor_steps=3000, baseline_steps=6000,
                                      eval_laps=5, max_speed=2.0, select_rounds=3, select_laps=5,
                                      kernel_cells_per_metre=40.0, kernel_modes=9, quick=True)
        values.update(overrides)
        return cls(**values)

    def validate(self) -> SpeedStudyConfig:
        if not self.maps:
            raise SupsafeError("the speed study needs at least one map")
        if not self.methods or any(m not in SPEED_METHODS for m in self.methods):
            raise SupsafeError(f"the speed study's methods must be some of {', '.join(SPEED_METHODS)}, "
                               f"got {', '.join(map(str, self.methods)) or 'none'}")
        for name in ("seeds", "supervisor_steps", "baseline_steps", "eval_laps", "select_laps",
                     "supervisor_update_every", "kernel_modes"):
            positive_int(name, getattr(self, name))
        non_negative_int("select_rounds", self.select_rounds)
        if self.jobs is not None:
            positive_int("jobs", self.jobs)
        for method in SPEED_METHODS:  # the rest (max_speed, speeds, mu, the kernel's, progress_reward): TrainConfig's
            _train_config(self, str(self.maps[0]), method, 0)
        return self


def study_method(row: dict) -> str:
    """The study's method of a results.json row (``options.method``)."""
    return str((row.get("options") or {}).get("method", row.get("method")))


def _map_path(name: str, maps_dir: Path | None) -> str:
    from ..track.maps import shipped_maps

    if maps_dir is not None:
        candidate = maps_dir / name / f"{name}.yaml"
        if candidate.is_file():
            return str(candidate)
    if name in shipped_maps() or name.endswith((".yaml", ".yml")):
        return name
    raise SupsafeError(f"unknown map '{name}': not a shipped map, a map yaml, or one of the paper's maps")


def _maps_dir(config: SpeedStudyConfig) -> Path | None:
    from ..track.maps import shipped_maps

    needs_shared = any(m in PAPER_MAPS or (m not in shipped_maps() and not m.endswith((".yaml", ".yml")))
                       for m in config.maps)
    return shared_maps_dir(config.shared_dir) if needs_shared else None


def _train_config(config: SpeedStudyConfig, path: str, method: str, seed: int):
    """The :class:`~supsafe.rl.train_config.TrainConfig` of one run of the study's ``method``."""
    from ..rl.td3 import TD3Config
    from ..rl.training import TrainConfig, select_every

    baseline = method == "baseline_speed"
    steps = config.baseline_steps if baseline else config.supervisor_steps
    speed: dict[str, Any] = {}
    if method != "supervised_2ms":
        speed = dict(max_speed=float(config.max_speed), speeds=config.speeds, mu=config.mu)
        if not baseline:  # the baseline has no kernel
            speed.update(kernel_cells_per_metre=float(config.kernel_cells_per_metre), kernel_modes=config.kernel_modes,
                         progress_reward=float(config.progress_reward),
                         progress_reward_unit=config.progress_reward_unit, step_cost=float(config.step_cost))
    if method == "supervised_2ms":
        speed["kernel_profile"] = config.constant_kernel_profile
    return TrainConfig(
        map=path, method="baseline" if baseline else "supervisor", steps=steps, seed=seed, out_dir=None,
        td3=TD3Config(torch_threads=1, buffer_size=max(steps, 1)), eval_laps=config.eval_laps,
        checkpoint_every=max(steps // 4, 1000), progress=False, tensorboard=False,
        select_every=select_every(steps, config.select_rounds), select_laps=config.select_laps,
        update_every=1 if baseline else config.supervisor_update_every, **speed,
    ).validate()


def _run_specs(config: SpeedStudyConfig, maps_dir: Path | None) -> list[RunSpec]:
    specs = []
    for name in config.maps:
        path = _map_path(name, maps_dir)
        for method in (m for m in SPEED_METHODS if m in config.methods):
            for seed in range(config.seeds):
                tc = _train_config(config, path, method, seed)
                run = f"{Path(name).stem}-{method}-s{seed}"
                payload = {"name": run, "map": Path(name).stem, "config": tc.to_dict(), "options": {"method": method}}
                specs.append(RunSpec(run, TRAIN_AND_TEST, payload, cost=tc.steps))
    return specs


#: Heading bins of a map's speed kernel where the study's own (the robust profile's 61) leave it empty or short
#: of the centerline: GBR to 6 m/s at 30 cells/m and 7 steering levels is empty at 61 (a 1.55 m passage at
#: (-11.30, 16.10); since the successor table samples both sides of the steering actuator's switches), and at
#: constant 2 m/s 121 bins did more there than 40 cells/m or 9 levels (docs/results.md, the speed study).
FINER_HEADINGS = 121


def _finer_speed_kernels(specs: list[RunSpec], log) -> tuple[list[RunSpec], list[str]]:
    """The speed-choosing supervised runs of a map whose speed kernel, at the study's parameters, is empty
    or covers less than the kernel choice's target of the centerline get one with :data:`FINER_HEADINGS`
    heading bins instead (``kernel_headings`` in their config), said in the log. The kernels are built
    (or found in the cache) here, once per map. Returns the specs and those maps."""
    from ..rl.training import TrainConfig
    from ..safety.coverage import centerline_coverage
    from ..safety.kernel_cache import get_kernel
    from ..safety.kernel_choice import DEFAULT_TARGET_COVERAGE
    from ..track.maps import load_map

    finer: dict[str, bool] = {}
    for spec in specs:
        if spec.payload["options"]["method"] != "supervised_speed":
            continue
        name = spec.payload["map"]
        if name not in finer:
            tc = TrainConfig.from_dict(spec.payload["config"])
            track = load_map(tc.map, despeckle=tc.despeckle, require_centerline=True)
            kernel, _ = get_kernel(track, tc.supervisor_kernel_params(), cache_dir=tc.kernel_cache_dir)
            coverage = centerline_coverage(kernel, track)
            finer[name] = kernel.empty or coverage.fraction < DEFAULT_TARGET_COVERAGE
            if finer[name]:
                what = "is empty" if kernel.empty else coverage.describe()
                log(f"speed kernel of {name} at {tc.supervisor_kernel_params().headings} heading bins {what}: "
                    f"its speed-choosing runs use {FINER_HEADINGS}")
            del kernel
        if finer[name]:
            spec.payload["config"]["kernel_headings"] = FINER_HEADINGS
    return specs, sorted(name for name, yes in finer.items() if yes)


def _config_dict(config: SpeedStudyConfig) -> dict:
    d = asdict(config)
    d["maps"] = list(config.maps)
    d["methods"] = list(config.methods)
    return d


def run_speed_study(config: SpeedStudyConfig, out, *, force: bool = False, log=print,
                    backend: Backend | None = None) -> dict:
    """Run the study into ``out``; returns ``{"report", "results", "figures", "failed", "wall_s"}``.
    A folder holding the ``results.json`` of an earlier call with the same config is resumed."""
    config.validate()
    header = {"config": _config_dict(config)}
    out = prepare_resumable_dir(out, STUDY_DIR_ENTRIES, force=force, kind="speed study", same=header, ignore=("jobs",))
    maps_dir = _maps_dir(config)
    started = time.perf_counter()
    specs = _run_specs(config, maps_dir)
    kernels_started = time.perf_counter()
    specs, finer = _finer_speed_kernels(specs, log)
    kernels = prepare_kernels([s.payload for s in specs], log)  # once per map and kernel, here, before any run is sent
    kernels_s = time.perf_counter() - kernels_started
    backend = backend if backend is not None else LocalBackend(config.jobs)
    results_file = ResultsFile(out / "results.json")
    done = run_all(specs, lambda s: out / "runs" / s.name, backend, results_file, header, force=force, log=log,
                   describe=_describe_run, kernels=kernels)
    order = {m: k for k, m in enumerate(SPEED_METHODS)}
    results = sorted(done.runs, key=lambda r: (r["map"], order.get(study_method(r), 9), r["seed"]))
    wall = time.perf_counter() - started
    results_file.write({**header, "wall_s": wall, "kernels_s": kernels_s, "runs": results, "failed": done.failed})
    if not results:
        raise SupsafeError(f"every run of the speed study failed (see {results_file.path}): {done.failed[0]['error']}")
    figures = make_speed_figures(results, out / "figures", maps_dir)
    report = write_speed_report(config, results, figures, out / "report.md", wall, kernels_s, failed=done.failed,
                                ran=None if backend.name == "local" else backend.describe(), finer_headings=finer)
    return {"report": report, "results": results, "wall_s": wall, "figures": figures, "failed": done.failed}


def _describe_run(row: dict) -> str:
    e, t = row["eval"], row["train"]
    return (f"{t['steps']} steps in {t['wall_s']:.0f} s, {t['training_crashes']} crashes, {t['interventions']} "
            f"interventions; test success {e['success_rate']:.0%}, "
            f"mean speed {_num(e.get('mean_speed_m_s'), '.2f')} m/s")


def _num(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


# ---------------------------------------------------------------------------------------------
# figures and report


def make_speed_figures(results: Sequence[dict], fig_dir: Path, maps_dir: Path | None = None) -> dict:
    """The study's figures; returns name -> path: ``speed_paths_MAP`` (seed 0's first test lap of each
    method coloured by speed), ``lap_times`` (bars over seeds) and ``interventions_training``."""
    from ..rl.evaluation import load_laps
    from ..rl.run_dir import load_run_config
    from ..rl.training import read_log
    from ..track.maps import load_map
    from .plots import plot_interventions_over_training, plot_lap_time_bars, plot_speed_paths

    fig_dir = Path(fig_dir)
    figures: dict[str, Path] = {}
    maps = sorted({r["map"] for r in results})
    for name in maps:
        rows = [r for r in results if r["map"] == name]
        track_map = load_map(load_run_config(rows[0]["run_dir"]).map, require_centerline=True)
        paths = {}
        for method in SPEED_METHODS:
            first = [r for r in rows if study_method(r) == method]
            if not first:
                continue
            laps = load_laps(Path(first[0]["run_dir"]) / "eval_laps.npz")
            if laps["paths"]:
                paths[METHOD_LABELS[method]] = (laps["paths"][0], laps["speeds"][0])
        figures[f"speed_paths_{name}"] = plot_speed_paths(track_map, paths, fig_dir / f"speed_paths_{name}.png",
                                                          title=f"{name}: seed {rows[0]['seed']}, first test lap")
    ran = [METHOD_LABELS[m] for m in SPEED_METHODS if any(study_method(r) == m for r in results)]
    bars = [{"map": r["map"], "method": METHOD_LABELS[study_method(r)], **r["eval"]} for r in results]
    figures["lap_times"] = plot_lap_time_bars(bars, fig_dir / "lap_times.png", methods=ran)
    series = []
    window = max(20, min(r["train"]["steps"] for r in results) // 20)
    for r in results:
        log = read_log(r["run_dir"])
        flag = log["intervened"] if study_method(r) != "baseline_speed" else log["collision"]
        series.append({"map": r["map"], "method": METHOD_LABELS[study_method(r)], "events": flag})
    figures["interventions_training"] = plot_interventions_over_training(
        series, fig_dir / "interventions_training.png", methods=ran, window=window)
    return figures


def _progress_text(config: SpeedStudyConfig) -> str:
    """The speed-choosing supervised reward on a step without an intervention, in words."""
    term = (f"{config.progress_reward:g} x progress / lap length" if config.progress_reward_unit == "lap"
            else f"{config.progress_reward:g} x progress [m]")
    return term + (f" - {config.step_cost:g} per step" if config.step_cost else "")


def write_speed_report(config: SpeedStudyConfig, results: Sequence[dict], figures: dict, path: Path, wall_s: float,
                       kernels_s: float, failed: Sequence[dict] = (), ran: str | None = None,
                       finer_headings: Sequence[str] = ()) -> Path:
    """The study's markdown report (``finer_headings``: the maps whose speed kernel has FINER_HEADINGS bins)."""
    maps = sorted({r["map"] for r in results})
    constant_kernel = ("the robust one chosen for the map" if config.constant_kernel_profile == "robust"
                       else f"profile {config.constant_kernel_profile}")
    levels = f"{config.speeds} speed levels" if config.speeds else "a speed level per 0.5 m/s"
    lines = [
        f"# supsafe speed study{' (quick version)' if config.quick else ''}",
        "",
        f"Maps {', '.join(maps)}; {config.seeds} seed(s); supervised {config.supervisor_steps} steps (an update every "
        f"{config.supervisor_update_every}), baseline {config.baseline_steps} steps; {config.eval_laps} test laps per "
        f"agent with the supervisor removed; {config.select_rounds} agent-selection round(s) of {config.select_laps} "
        f"laps. Speed kernel: top {config.max_speed:g} m/s, {levels}, "
        f"{config.kernel_modes} steering levels, {config.kernel_cells_per_metre:g} cells/m"
        f"{'' if config.mu is None else f', mu {config.mu:g}'}"
        + (f" ({FINER_HEADINGS} heading bins on {', '.join(finer_headings)}, where 61 left it empty or short of the "
           "centerline)" if finer_headings else "")
        + "; the constant-speed agents' kernel: "
        f"{constant_kernel}. Speed-choosing supervised reward: -1 at an intervention, else "
        f"{_progress_text(config)}. Wall time {wall_s:.0f} s (kernels {kernels_s:.0f} s) "
        f"{ran or f'with {config.jobs or os.cpu_count()} worker(s)'}.",
        "",
        "Values are `mean [min, max]` over seeds; lap times over completed test laps.",
        "",
    ]
    if failed:
        lines += [f"**{len(failed)} run(s) failed** and are left out:", ""]
        lines += [f"- `{f['name']}`: {f['error']}" for f in failed] + [""]
    lines += [
        "| map | method | success | lap time [s] | mean speed [m/s] | top speed [m/s] | crashes in training "
        "| interventions in training | test crashes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in maps:
        for method in SPEED_METHODS:
            group = [r for r in results if r["map"] == name and study_method(r) == method]
            if not group:
                continue
            ev = [r["eval"] for r in group]
            crashes = [r["train"]["training_crashes"] for r in group]
            inter = [r["train"]["interventions"] for r in group]
            success = format_stats(value_stats(e["success_rate"] for e in ev), pct=True)
            lines.append(
                f"| {name} | {METHOD_LABELS[method]} | {success} "
                f"| {format_stats(value_stats(e.get('lap_time_s') for e in ev), '.1f')} "
                f"| {format_stats(value_stats(e.get('mean_speed_m_s') for e in ev), '.2f')} "
                f"| {format_stats(value_stats(e.get('max_speed_m_s') for e in ev), '.2f')} "
                f"| {sum(crashes)} (per seed {crashes}) "
                f"| {'—' if method == 'baseline_speed' else format_stats(value_stats(inter), '.0f')} "
                f"| {sum(e['crashes'] for e in ev)} |")
    lines += ["", "## Figures", ""]
    for key, fig in figures.items():
        lines += [f"![{key}]({Path(fig).relative_to(path.parent).as_posix()})", ""]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
