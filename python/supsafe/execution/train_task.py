"""The task of a training run in a study or a sweep: train one agent (``supsafe.rl.training``),
then test the selected agent and the agent trained last with the supervisor removed; and the
kernels such runs need, built once in the driver before any run is sent to a worker."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import SupsafeError
from .kernel_files import KernelFile, kernel_files

__all__ = ["TRAIN_AND_TEST", "prepare_kernels", "train_and_test"]

#: The task name of :func:`train_and_test` in a :class:`~supsafe.execution.run_spec.RunSpec`.
TRAIN_AND_TEST = "supsafe.execution.train_task:train_and_test"


def train_and_test(payload: dict, run_dir: str) -> dict:
    """``payload``: ``name``, ``map`` (its short name), ``config`` (a
    :class:`~supsafe.rl.train_config.TrainConfig` dict; its ``out_dir`` is ``run_dir``) and,
    optionally, ``options`` (a sweep's point, copied into the row). Writes the run directory and
    ``eval.json`` / ``eval_last.json`` with their laps; returns the run's row."""
    import torch

    torch.set_num_threads(1)
    from ..rl.evaluation import EvalConfig, evaluate_agent, save_laps
    from ..rl.training import TrainConfig, train
    from ..track.maps import load_map

    config = TrainConfig.from_dict({**payload["config"], "out_dir": str(run_dir)})
    out = Path(run_dir)
    start = time.perf_counter()
    summary = train(config, force=True)
    agent, last = summary.pop("agent"), summary.pop("last_agent")
    track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
    evals: dict[str, dict] = {}
    for key, who in (("eval", agent), ("eval_last", last)):
        if key == "eval_last" and who is agent:
            evals[key] = evals["eval"]  # no selection: the agent is the last one
            continue
        metrics, laps = evaluate_agent(who, track_map, EvalConfig(laps=config.eval_laps), max_speed=config.max_speed,
                                       speed=config.speed)
        (out / f"{key}.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        save_laps(out / f"{key}_laps.npz", laps)
        evals[key] = metrics
    row = {
        "name": payload["name"],
        "map": payload["map"],
        "method": config.method,
        "seed": config.seed,
        "run_dir": str(out),
        "train": summary,
        "eval": evals["eval"],
        "eval_last": evals["eval_last"],
        "job_wall_s": time.perf_counter() - start,
    }
    if "options" in payload:
        row["options"] = payload["options"]
    return row


def prepare_kernels(payloads: Iterable[dict], log: Callable[[str], None] = print) -> list[KernelFile]:
    """Build (or find in the cache) every kernel the runs of ``payloads`` (:func:`train_and_test`'s)
    use, each once and as the runs fetch it, so that the workers only load it from the cache;
    returns the cache files the runs will read (for a backend whose workers do not see this
    machine's cache: :mod:`supsafe.execution.kernel_files`)."""
    from ..rl.training import TrainConfig
    from ..safety.kernel_cache import get_kernel
    from ..track.maps import load_map

    seen = set()
    files: list[KernelFile] = []
    for payload in payloads:
        config = TrainConfig.from_dict(payload["config"])
        if not (config.method == "supervisor" or (config.select_every > 0 and config.validates_with_supervisor)):
            continue
        params = config.supervisor_kernel_params()  # a speed kernel's (max_speed), else None: the profile's
        key = (str(config.map), config.despeckle, config.kernel_profile, config.kernel_cache_dir,
               None if params is None else str(params.to_dict()))
        if key in seen:
            continue
        seen.add(key)
        track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
        try:
            kernel, info = get_kernel(track_map, params, profile=config.kernel_profile,
                                      cache_dir=config.kernel_cache_dir)
        except SupsafeError as exc:
            raise SupsafeError(f"kernel of {config.map}: {exc}") from None
        how = "cached" if info["cached"] else "built in {:.1f} s".format(info["build_s"])
        log(f"kernel {payload.get('map', track_map.name)}: {how} ({info['path']})")
        files += [f for f in kernel_files(track_map, info, config.kernel_cache_dir, kernel) if f not in files]
    return files
