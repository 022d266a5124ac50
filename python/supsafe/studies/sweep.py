"""A sweep (``supsafe sweep SPEC.yaml``): a grid of training runs over maps × seeds × methods × any
training option, written as yaml, each run trained and tested as a study's run is
(:mod:`supsafe.execution.train_task`), on the local pool or on Ray.

The spec::

    maps: [lab17, aut]            # shipped map names, map yaml paths, or the paper's maps (under --shared)
    seeds: 2                      # seeds 0 and 1; or a list: [0, 5, 7]
    methods: [supervisor, baseline]   # or a mapping, each with its own options:
                                      #   {supervisor: {steps: 2000}, baseline: {steps: 4000}}
    options:                      # TrainConfig fields for every run; td3.FIELD for the agent's
      eval_laps: 5
      kernel_profile: paper
    grid:                         # each a list of values: every combination is run
      update_every: [1, 4]
      td3.actor_lr: [0.001, 0.0003]

Besides :class:`~supsafe.rl.train_config.TrainConfig`'s fields, ``select_rounds`` (agent-selection
rounds, as in the study) may be given anywhere an option may. Unset options are the simulation
study's: 40k baseline and 6k supervised steps, one update every 4 supervised steps, 12 selection
rounds, 20 test laps. The kernel options are TrainConfig's: ``kernel_profile`` and ``despeckle``.

Layout of the output directory::

    runs/<map>-<method>-s<seed>[-<option>=<value>...]/   each run's directory
    sweep.yaml       the spec, as read
    results.json     a row per finished run (``options``: its grid point), failed runs apart
    summary.md       per map, method and grid point: success rate, lap time, crashes, interventions over seeds
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import re
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml

from ..errors import SupsafeError
from ..execution.backend import Backend
from ..execution.local_backend import LocalBackend
from ..execution.results_file import ResultsFile
from ..execution.resumable_dir import prepare_resumable_dir
from ..execution.run_spec import RunSpec
from ..execution.runner import run_all
from ..execution.train_task import TRAIN_AND_TEST, prepare_kernels
from ..rl.train_config import DEFAULT_SELECT_ROUNDS, METHODS, SUPERVISED_UPDATE_EVERY
from .sim import PAPER_MAPS, shared_maps_dir
from .tables import format_stats, value_stats

__all__ = ["SWEEP_DIR_ENTRIES", "load_sweep_spec", "sweep_runs", "run_sweep"]

#: What a sweep directory holds (all that ``--force`` may delete).
SWEEP_DIR_ENTRIES = ("runs", "sweep.yaml", "results.json", "summary.md")

_SPEC_KEYS = ("maps", "seeds", "methods", "options", "grid")
#: Set by the sweep itself, per run.
_AXES = ("map", "method", "seed", "out_dir")
_METHOD_DEFAULTS: dict[str, dict[str, Any]] = {
    "baseline": {"steps": 40_000, "update_every": 1},
    "supervisor": {"steps": 6_000, "update_every": SUPERVISED_UPDATE_EVERY},
}


def load_sweep_spec(path: str | Path) -> dict:
    """The spec in the yaml file ``path``, checked and in its full form: ``maps`` (list),
    ``seeds`` (list of ints), ``methods`` (name -> options), ``options``, ``grid`` (name -> list)."""
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise SupsafeError(f"{path}: cannot read the sweep spec ({' '.join(str(exc).split())})") from None
    return check_sweep_spec(raw, where=str(path))


def check_sweep_spec(raw: Any, where: str = "sweep spec") -> dict:
    """:func:`load_sweep_spec`'s checks on a spec already read."""
    if not isinstance(raw, dict):
        raise SupsafeError(f"{where}: a sweep spec is a mapping with {', '.join(_SPEC_KEYS)}")
    unknown = sorted(set(raw) - set(_SPEC_KEYS))
    if unknown:
        raise SupsafeError(f"{where}: unknown key(s) {unknown} (known: {', '.join(_SPEC_KEYS)})")
    maps = raw.get("maps")
    if isinstance(maps, str):
        maps = [maps]
    if not isinstance(maps, list) or not maps or not all(isinstance(m, str) and m for m in maps):
        raise SupsafeError(f"{where}: maps must be a non-empty list of map names or yaml paths")
    seeds = raw.get("seeds", 1)
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds <= 0:
            raise SupsafeError(f"{where}: seeds must be a positive count or a list of seeds, got {seeds}")
        seeds = list(range(seeds))
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
            or len(set(seeds)) != len(seeds)):
        raise SupsafeError(f"{where}: seeds must be a positive count or a list of distinct non-negative integers")
    methods = raw.get("methods", list(METHODS))
    if isinstance(methods, str):
        methods = [methods]
    if isinstance(methods, list):
        methods = {m: {} for m in methods}
    if not isinstance(methods, dict) or not methods:
        raise SupsafeError(f"{where}: methods must be a list of {' or '.join(METHODS)}, or a mapping to options")
    for method, options in methods.items():
        if method not in METHODS:
            raise SupsafeError(f"{where}: unknown method {method!r} (expected one of: {', '.join(METHODS)})")
        methods[method] = _check_options(options or {}, f"{where}: methods.{method}")
    options = _check_options(raw.get("options") or {}, f"{where}: options")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict):
        raise SupsafeError(f"{where}: grid must map option names to lists of values")
    for key, values in grid.items():
        _check_options({key: None}, f"{where}: grid")
        if not isinstance(values, list) or not values:
            raise SupsafeError(f"{where}: grid.{key} must be a non-empty list of values")
    return {"maps": list(maps), "seeds": list(seeds), "methods": methods, "options": options,
            "grid": {k: list(v) for k, v in grid.items()}}


def _check_options(options: Any, where: str) -> dict:
    if not isinstance(options, dict):
        raise SupsafeError(f"{where} must be a mapping of option names to values")
    for key in options:
        if not isinstance(key, str) or not key:
            raise SupsafeError(f"{where}: option names are strings, got {key!r}")
        if key in _AXES:
            raise SupsafeError(f"{where}: {key} is set by the sweep (maps, methods, seeds and the run directory)")
    return dict(options)


def sweep_runs(spec: dict, shared_dir: str | None = None) -> list[RunSpec]:
    """Every run of the (checked) spec, in grid order; each payload is a complete TrainConfig."""
    from ..rl.td3 import TD3Config
    from ..rl.training import TrainConfig, select_every

    grid_keys = list(spec["grid"])
    points = [dict(zip(grid_keys, values)) for values in itertools.product(*(spec["grid"][k] for k in grid_keys))]
    runs = []
    for map_name in spec["maps"]:
        path, short = _resolve_map(map_name, shared_dir)
        for method, method_options in spec["methods"].items():
            for point in points:
                for seed in spec["seeds"]:
                    values: dict[str, Any] = {"eval_laps": 20, "select_rounds": DEFAULT_SELECT_ROUNDS,
                                              **_METHOD_DEFAULTS[method], **spec["options"], **method_options,
                                              **point}
                    rounds = values.pop("select_rounds")
                    td3 = {k.split(".", 1)[1]: values.pop(k) for k in list(values) if k.startswith("td3.")}
                    steps = values.get("steps")
                    td3 = {"torch_threads": 1, "buffer_size": steps if isinstance(steps, int) else None, **td3}
                    if td3["buffer_size"] is None:
                        td3.pop("buffer_size")
                    values = {"progress": False, "tensorboard": False,
                              "checkpoint_every": max(steps // 4, 1000) if isinstance(steps, int) else 1000,
                              **values}
                    if values.get("schedule") == "paper":
                        values["update_every"] = 1  # the paper schedule has its own rhythm
                    name = _run_name(short, method, seed, point)
                    try:
                        td3_config = TD3Config.from_dict({**TD3Config().to_dict(), **td3})
                        config = TrainConfig(map=path, method=method, seed=seed, td3=td3_config,
                                             **_known(values, TrainConfig))
                        if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 0:
                            raise SupsafeError(f"select_rounds must be a non-negative integer, got {rounds!r}")
                        config.select_every = select_every(config.steps, rounds)
                        config.validate()
                    except (SupsafeError, TypeError, ValueError) as exc:
                        raise SupsafeError(f"sweep run {name}: {exc}") from None
                    payload = {"name": name, "map": short, "config": config.to_dict(),
                               "options": {k: point[k] for k in grid_keys}}
                    runs.append(RunSpec(name, TRAIN_AND_TEST, payload, cost=config.steps))
    return runs


def _known(values: dict, cls) -> dict:
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - fields)
    if unknown:
        raise SupsafeError(f"unknown option(s) {unknown} (TrainConfig fields, td3.FIELD, or select_rounds)")
    return values


def _resolve_map(name: str, shared_dir: str | None) -> tuple[str, str]:
    """(what TrainConfig.map gets, the short name in run names and rows)."""
    from ..track.maps import shipped_maps

    as_path = Path(name)
    if as_path.suffix in (".yaml", ".yml"):
        if not as_path.is_file():
            raise SupsafeError(f"map {name}: no such file")
        return str(as_path.resolve()), as_path.stem
    if name in shipped_maps() and name not in PAPER_MAPS:
        return name, name
    candidate = shared_maps_dir(shared_dir) / name / f"{name}.yaml"
    if candidate.is_file():
        return str(candidate), name
    raise SupsafeError(f"unknown map '{name}': not a shipped map, a yaml path, or under the shared maps folder")


def _run_name(map_name: str, method: str, seed: int, point: dict) -> str:
    parts = [f"{map_name}-{method}-s{seed}"]
    for key, value in point.items():
        text = value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))
        parts.append(f"{key}={text}")
    return re.sub(r"[^A-Za-z0-9._=,-]", "_", "-".join(parts))


def run_sweep(spec: dict, out, *, force: bool = False, log: Callable[[str], None] = print,
              backend: Backend | None = None, shared_dir: str | None = None) -> dict:
    """Run the sweep ``spec`` (checked: :func:`load_sweep_spec`) into ``out``; a folder holding an
    earlier call's ``results.json`` is resumed. Returns ``{"results", "failed", "summary", "wall_s"}``."""
    spec = check_sweep_spec(spec)
    runs = sweep_runs(spec, shared_dir)
    out = prepare_resumable_dir(out, SWEEP_DIR_ENTRIES, force=force, kind="sweep")
    started = time.perf_counter()
    (out / "sweep.yaml").write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    kernels = prepare_kernels([r.payload for r in runs], log)
    backend = backend if backend is not None else LocalBackend()
    results_file = ResultsFile(out / "results.json")
    header = {"spec": spec}
    done = run_all(runs, lambda r: out / "runs" / r.name, backend, results_file, header, force=force, log=log,
                   describe=_describe, kernels=kernels)
    wall = time.perf_counter() - started
    results_file.write({**header, "wall_s": wall, "runs": done.runs, "failed": done.failed})
    summary = write_summary(out / "summary.md", spec, done.runs, done.failed, wall)
    return {"results": done.runs, "failed": done.failed, "summary": summary, "wall_s": wall,
            "ran": done.ran, "reused": done.reused}


def _describe(row: dict) -> str:
    t, e = row["train"], row["eval"]
    return (f"{t['steps']} steps, {t['training_crashes']} crashes, {t['interventions']} interventions; "
            f"test success {e['success_rate']:.0%}")


def write_summary(path: Path, spec: dict, rows: Sequence[dict], failed: Sequence[dict], wall_s: float) -> Path:
    """Per map, method and grid point, over its seeds: the test success rate, the normalised lap
    time, crashes during training and interventions (failed runs apart)."""
    keys = list(spec["grid"])
    lines = ["# supsafe sweep", "",
             f"{len(rows)} run(s) finished, {len(failed)} failed; maps {', '.join(spec['maps'])}; seeds "
             f"{', '.join(str(s) for s in spec['seeds'])}; wall time of this call {wall_s:.0f} s. Values are "
             "`mean [min, max]` over seeds; tests with the supervisor removed.", "",
             "| map | method | " + "".join(f"{k} | " for k in keys)
             + "runs | success rate | normalised lap time | crashes in training | interventions |",
             "|---|---|" + "---|" * len(keys) + "---|---|---|---|---|"]
    groups: dict[tuple, list] = {}
    for row in rows:
        point = row.get("options") or {}
        groups.setdefault((row["map"], row["method"], json.dumps([point.get(k) for k in keys])), []).append(row)
    for (map_name, method, point_text), group in groups.items():
        point = json.loads(point_text)
        ev = [r["eval"] for r in group]
        lines.append(
            f"| {map_name} | {method} | " + "".join(f"{v} | " for v in point) + f"{len(group)} | "
            f"{format_stats(value_stats([e['success_rate'] for e in ev]), pct=True)} | "
            f"{format_stats(value_stats([e['normalised_lap_time'] for e in ev]), '.3f')} | "
            f"{sum(r['train']['training_crashes'] for r in group)} | "
            f"{format_stats(value_stats([r['train']['interventions'] for r in group]), '.0f')} |")
    if failed:
        lines += ["", "## Failed runs (left out above; a rerun tries them again)", ""]
        lines += [f"- `{f['name']}`: {f['error']}" for f in failed]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
