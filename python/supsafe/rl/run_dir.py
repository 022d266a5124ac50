"""The layout of a training run directory, which training writes and evaluation reads.

A run directory holds ``config.json`` (the :class:`~supsafe.rl.train_config.TrainConfig`), the
per-step log (``log.csv``, ``log.jsonl``, or ``log.mcap`` with ``metadata.yaml``: the directory is
then a ROS 2 bag), ``checkpoint.pt`` (to resume), ``agent.pt`` (the
result), ``agent_last.pt`` (the agent trained last, with agent selection), ``summary.json``,
``tensorboard/``, and what evaluation adds (``eval*.json``, ``eval*_laps.npz``).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import SupsafeError
from ..output_dir import prepare_output_dir
from .train_config import LOG_FORMATS, TrainConfig

__all__ = ["CONFIG_FILE", "CHECKPOINT_FILE", "AGENT_FILE", "LAST_AGENT_FILE", "SUMMARY_FILE", "TENSORBOARD_DIR",
           "RUN_DIR_ENTRIES", "run_files", "load_run_config", "prepare_run_dir"]

CONFIG_FILE = "config.json"
CHECKPOINT_FILE = "checkpoint.pt"
AGENT_FILE = "agent.pt"
LAST_AGENT_FILE = "agent_last.pt"
SUMMARY_FILE = "summary.json"
TENSORBOARD_DIR = "tensorboard"
#: Every name a run directory may hold (glob patterns): what ``--force`` may delete.
RUN_DIR_ENTRIES = (CONFIG_FILE, *(f"log.{fmt}" for fmt in LOG_FORMATS), CHECKPOINT_FILE, AGENT_FILE,
                   LAST_AGENT_FILE, SUMMARY_FILE, TENSORBOARD_DIR, "eval*.json", "eval*_laps.npz",
                   "metadata.yaml", ".log.mcap.resume", "eval*_bag")  # the last three: --log-format mcap

#: Fields a resumed run must share with the run it continues.
_RESUME_FIELDS = ("map", "method", "seed", "schedule", "car_period", "kernel_profile", "log_format",
                  "baseline_max_episode_steps", "select_every", "select_laps", "select_lap_fraction",
                  "select_with_supervisor", "exploration_noise_final", "update_every")


def run_files(out_dir: str | Path, log_format: str = "csv") -> dict:
    """Paths of the files a run directory holds."""
    d = Path(out_dir)
    return {
        "config": d / CONFIG_FILE,
        "log": d / f"log.{log_format}",
        "checkpoint": d / CHECKPOINT_FILE,
        "agent": d / AGENT_FILE,
        "agent_last": d / LAST_AGENT_FILE,
        "summary": d / SUMMARY_FILE,
        "tensorboard": d / TENSORBOARD_DIR,
    }


def load_run_config(out_dir: str | Path) -> TrainConfig:
    """The :class:`TrainConfig` saved in a run directory."""
    path = Path(out_dir) / CONFIG_FILE
    if not path.is_file():
        raise SupsafeError(f"{out_dir}: not a training run directory (no {CONFIG_FILE})")
    try:
        values = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SupsafeError(f"{path}: unreadable run configuration ({exc})") from None
    if not isinstance(values, dict):
        raise SupsafeError(f"{path}: run configuration is not a JSON object")
    return TrainConfig.from_dict(values)


def prepare_run_dir(config: TrainConfig, resume: bool, force: bool) -> Path | None:
    """The run directory of ``config`` ready for training (None when the run keeps nothing on disk):
    with ``resume``, an existing run started with the same settings; else an empty (or, with
    ``force``, cleared) folder."""
    if config.out_dir is None:
        if resume:
            raise SupsafeError("resume needs an output directory")
        return None
    out = Path(config.out_dir)
    if resume and force:
        raise SupsafeError("choose either resume or force, not both")
    if not resume:
        return prepare_output_dir(out, RUN_DIR_ENTRIES, force=force, kind="run",
                                  exists_hint="use --resume to continue it or --force to replace it")
    if not (out / CONFIG_FILE).is_file():
        raise SupsafeError(f"{out}: nothing to resume (no {CONFIG_FILE})")
    saved = load_run_config(out)
    for name in _RESUME_FIELDS:
        if getattr(saved, name) != getattr(config, name):
            raise SupsafeError(
                f"{out}: cannot resume: the run was started with {name}={getattr(saved, name)!r}, "
                f"not {getattr(config, name)!r}"
            )
    if saved.td3 != config.td3:
        raise SupsafeError(f"{out}: cannot resume: the run was started with other TD3 settings")
    return out
