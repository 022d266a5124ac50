"""Training loops: TD3 with the safety supervisor (the paper's reformulation) and the conventional
baseline, on the simulator.

One loop serves both methods; what differs is the wrapper around the environment:

* ``method="supervisor"``: :class:`~supsafe.sim.wrappers.SupervisorWrapper`. The only reward is -1 when
  the supervisor intervenes, which also ends the learner's episode (a terminal transition) without
  resetting the car.
* ``method="baseline"``: :class:`~supsafe.sim.wrappers.BaselineReward`. Progress reward, +1 per lap,
  -1 and a reset on a crash; episodes are also truncated after ``baseline_max_episode_steps``.

Two update schedules: ``"every_step"`` (one TD3 update after every environment step, the simulation
study) and ``"car"`` (collect ``car_period`` steps, then ``car_period`` updates — the real car stopped
every 20 steps to train).

Agent selection (``select_every`` > 0; off by default, as in the paper, where the agent trained
last is the result): TD3's actor changes a lot from one update to the next, and a policy that
drove well a few hundred steps ago can fail a corner after the next updates (measured on MCO, seed
2: the last actor completed 0 of 20 test laps, the snapshots taken every 500 steps from step 1500
to 5500 all completed 20 of 20). Every ``select_every`` steps, and at the end, two candidate
policies drive ``select_laps`` validation laps of ``select_lap_fraction`` of the track
(:class:`~supsafe.rl.evaluation.Validator`, starts drawn from the seed, not the test laps' starts): the online actor and the target actor (its
Polyak average, tau = 0.005, i.e. over about the last 200 actor updates). The best-ranked
candidate of the run is kept: most laps completed alone, then fewest interventions per lap, then
the longest drive alone, then the latest. The supervised method validates with the supervisor on
(no crash; an intervention-free lap is exactly the lap the policy drives alone), so the protocol
runs on a real car too; the baseline validates without it (it trains in simulation, where a crash
costs nothing).

A run directory holds ``config.json``, the per-step log (``log.csv`` or ``log.jsonl``: agent action,
applied action, intervention, reward, pose, ...), ``checkpoint.pt`` (agent, replay buffer, RNG
states, the environment's state, the selection so far and the log's offset, written every
``checkpoint_every`` steps), ``agent.pt`` (the result: the selected agent, or the last one when
selection is off), ``agent_last.pt`` (the last agent, when selection is on) and ``summary.json``.
An interrupted run resumed with ``train(config, resume=True)`` continues from its last checkpoint:
the log is cut back to what that checkpoint had written, so no logged step is lost or duplicated,
and the continuation (selection included) is the same as an uninterrupted run's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from ..errors import SupsafeError
from ..track.maps import DEFAULT_MAP

__all__ = [
    "METHODS",
    "SCHEDULES",
    "LOG_COLUMNS",
    "TrainConfig",
    "train",
    "read_log",
    "load_run_config",
    "run_files",
    "make_training_env",
    "make_validator",
    "select_every",
    "DEFAULT_SELECT_ROUNDS",
    "SUPERVISED_UPDATE_EVERY",
]

METHODS = ("supervisor", "baseline")
SCHEDULES = ("every_step", "car")
LOG_FORMATS = ("csv", "jsonl")

#: Columns of the per-step log, in order (angles in rad, positions in m, the pose *after* the step).
LOG_COLUMNS = (
    "step",  # global environment step, 0-based
    "episode",  # learner episode (supervised: ends at each intervention)
    "agent_steer",  # steering the agent asked for [rad]
    "applied_steer",  # steering applied to the car [rad]
    "applied_speed",  # speed command applied [m/s]
    "intervened",  # 1 when the supervisor replaced the action
    "status",  # supervisor status: safe / intervened / no_safe_action ("" for the baseline)
    "reward",
    "terminated",
    "truncated",
    "collision",  # 1 when the car collided in this step
    "x",
    "y",
    "yaw",
    "speed",
    "laps",  # laps completed since the car was last reset
    "progress",  # arc length driven along the centerline since the car was last reset [m]
)

#: Agent-selection rounds of `supsafe train` and of the study.
DEFAULT_SELECT_ROUNDS = 12
#: TD3 updates per step of supervised runs in `supsafe train`, the demo and the study: one every 4
#: steps (see :attr:`supsafe.studies.sim.StudyConfig.supervisor_update_every` for the measurements).
SUPERVISED_UPDATE_EVERY = 4


def select_every(steps: int, rounds: int) -> int:
    """Steps between selection rounds so that ``rounds`` rounds (the last at the end) fit in
    ``steps`` steps; 0 (no selection) for ``rounds`` <= 0."""
    return 0 if rounds <= 0 else max(-(-int(steps) // int(rounds)), 1)


_CONFIG_FILE = "config.json"
_CHECKPOINT_FILE = "checkpoint.pt"
_AGENT_FILE = "agent.pt"
_LAST_AGENT_FILE = "agent_last.pt"
_SUMMARY_FILE = "summary.json"
_TB_DIR = "tensorboard"


# ---------------------------------------------------------------------------------------------
# configuration


def _td3_default():
    from .td3 import TD3Config

    return TD3Config()


@dataclass
class TrainConfig:
    """Everything that determines a training run (saved as ``config.json`` in the run directory)."""

    map: str = DEFAULT_MAP
    """Shipped map name or path to a map yaml (the map needs a centerline)."""
    method: str = "supervisor"
    """``"supervisor"`` (the paper's reformulation) or ``"baseline"`` (conventional shaped reward)."""
    steps: int = 6000
    """Environment steps (10 Hz planner periods) to train for."""
    seed: int = 0
    """Seed of the agent, its replay buffer and the environment."""
    out_dir: Optional[str] = None
    """Run directory; ``None`` keeps nothing on disk (no log, no checkpoints)."""
    td3: Any = field(default_factory=_td3_default)
    """:class:`~supsafe.rl.td3.TD3Config` (the paper's hyperparameters by default). Its ``seed`` is
    replaced by :attr:`seed`."""
    schedule: str = "every_step"
    """``"every_step"``: one update per step; ``"car"``: ``car_period`` steps then ``car_period``
    updates (the paper's on-car schedule)."""
    car_period: int = 20
    """Steps collected (and updates run) per round of the ``"car"`` schedule."""
    update_every: int = 1
    """``"every_step"`` schedule: one TD3 update every this many environment steps (1: an update
    per step). The paper gives no ratio for simulation; fewer updates let the actor change less
    between steps (see the study's settings)."""
    kernel_profile: str = "robust"
    """Viability-kernel profile of the supervisor: ``"robust"`` (sound) or ``"paper"``."""
    kernel_cache_dir: Optional[str] = None
    """Where built kernels are cached (default: :func:`supsafe.safety.supervisor.default_cache_dir`)."""
    baseline_max_episode_steps: int = 3000
    """Baseline only: an episode is truncated (and the car reset) after this many steps."""
    eval_laps: int = 20
    """Test laps run by ``supsafe evaluate`` / the study after training."""
    eval_time_limit_s: Optional[float] = None
    """Time limit of one test lap [s]; ``None``: 3x the centerline length at the driving speed."""
    log_format: str = "csv"
    """Per-step log format: ``"csv"`` or ``"jsonl"``."""
    checkpoint_every: int = 1000
    """Steps between checkpoints (and log flushes)."""
    progress: bool = True
    """Show a progress bar (tqdm when installed, else a line every few seconds)."""
    tensorboard: bool = True
    """Write TensorBoard scalars to ``<out_dir>/tensorboard`` when tensorboard is installed."""
    exploration_noise_final: Optional[float] = None
    """Exploration schedule: the noise's std goes linearly from ``td3.exploration_noise`` (the
    paper's 0.1) at the first step to this value at the last; None keeps it constant (the paper).
    With the sound kernel, noise near its boundary keeps causing interventions late in a run."""
    select_every: int = 0
    """Steps between agent-selection rounds (see the module docstring); 0: no selection, the
    result is the agent trained last (the paper's protocol)."""
    select_laps: int = 20
    """Validation laps each candidate policy drives in a selection round."""
    select_lap_fraction: float = 0.25
    """Length of a validation lap as a fraction of the centerline (short laps from many starts)."""
    select_with_supervisor: Optional[bool] = None
    """Validation laps with the supervisor on (True) or off (False); None: on for the supervised
    method, off for the baseline."""

    def validate(self) -> "TrainConfig":
        """Raise :class:`SupsafeError` naming the first bad field; return self."""
        from .td3 import TD3Config

        if self.method not in METHODS:
            raise SupsafeError(f"unknown method '{self.method}' (expected one of: {', '.join(METHODS)})")
        if self.schedule not in SCHEDULES:
            raise SupsafeError(f"unknown schedule '{self.schedule}' (expected one of: {', '.join(SCHEDULES)})")
        if self.log_format not in LOG_FORMATS:
            raise SupsafeError(f"unknown log format '{self.log_format}' (expected one of: {', '.join(LOG_FORMATS)})")
        if self.kernel_profile not in ("robust", "paper"):
            raise SupsafeError(f"unknown kernel profile '{self.kernel_profile}' (expected robust or paper)")
        for name in ("steps", "car_period", "baseline_max_episode_steps", "eval_laps", "checkpoint_every",
                     "select_laps", "update_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise SupsafeError(f"{name} must be a positive integer, got {v!r}")
        for name in ("seed", "select_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise SupsafeError(f"{name} must be a non-negative integer, got {v!r}")
        if self.schedule == "car" and self.update_every != 1:
            raise SupsafeError("update_every applies to the every_step schedule (the car schedule runs car_period "
                               "updates every car_period steps)")
        final = self.exploration_noise_final
        if final is not None and not (
            isinstance(final, (int, float)) and not isinstance(final, bool) and math.isfinite(final) and final >= 0
        ):
            raise SupsafeError(f"exploration_noise_final must be None or a non-negative number, got {final!r}")
        if not (isinstance(self.select_lap_fraction, (int, float)) and 0.0 < self.select_lap_fraction <= 1.0):
            raise SupsafeError(f"select_lap_fraction must be in (0, 1], got {self.select_lap_fraction!r}")
        if self.select_with_supervisor not in (None, True, False):
            raise SupsafeError(
                f"select_with_supervisor must be None, True or False, got {self.select_with_supervisor!r}")
        if self.eval_time_limit_s is not None and not (
            isinstance(self.eval_time_limit_s, (int, float)) and math.isfinite(self.eval_time_limit_s)
            and self.eval_time_limit_s > 0
        ):
            raise SupsafeError(f"eval_time_limit_s must be a positive number, got {self.eval_time_limit_s!r}")
        if not isinstance(self.map, (str, os.PathLike)) or not str(self.map):
            raise SupsafeError(f"map must be a map name or path, got {self.map!r}")
        if not isinstance(self.td3, TD3Config):
            raise SupsafeError(f"td3 must be a TD3Config, got {type(self.td3).__name__}")
        self.td3.validate()
        return self

    @property
    def validates_with_supervisor(self) -> bool:
        """Whether selection's validation laps run with the supervisor on."""
        if self.select_with_supervisor is None:
            return self.method == "supervisor"
        return bool(self.select_with_supervisor)

    def exploration_noise_at(self, step: int) -> float:
        """Std of the exploration noise at (0-based) ``step``: see :attr:`exploration_noise_final`."""
        start = float(self.td3.exploration_noise)
        if self.exploration_noise_final is None:
            return start
        frac = min(max(step / max(self.steps - 1, 1), 0.0), 1.0)
        return start + (float(self.exploration_noise_final) - start) * frac

    def agent_config(self):
        """The TD3 configuration actually used: ``td3`` with this run's seed."""
        return dataclasses.replace(self.td3, seed=int(self.seed))

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["td3"] = self.td3.to_dict()
        d["map"] = os.fspath(self.map)
        return d

    @classmethod
    def from_dict(cls, values: dict) -> "TrainConfig":
        from .td3 import TD3Config

        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise SupsafeError(f"TrainConfig: unknown fields {sorted(unknown)}")
        values = dict(values)
        if isinstance(values.get("td3"), dict):
            values["td3"] = TD3Config.from_dict(values["td3"])
        return cls(**values).validate()


def run_files(out_dir: str | Path, log_format: str = "csv") -> dict:
    """Paths of the files a run directory holds."""
    d = Path(out_dir)
    return {
        "config": d / _CONFIG_FILE,
        "log": d / f"log.{log_format}",
        "checkpoint": d / _CHECKPOINT_FILE,
        "agent": d / _AGENT_FILE,
        "agent_last": d / _LAST_AGENT_FILE,
        "summary": d / _SUMMARY_FILE,
        "tensorboard": d / _TB_DIR,
    }


def load_run_config(out_dir: str | Path) -> TrainConfig:
    """The :class:`TrainConfig` saved in a run directory."""
    path = Path(out_dir) / _CONFIG_FILE
    if not path.is_file():
        raise SupsafeError(f"{out_dir}: not a training run directory (no {_CONFIG_FILE})")
    try:
        values = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SupsafeError(f"{path}: unreadable run configuration ({exc})") from None
    if not isinstance(values, dict):
        raise SupsafeError(f"{path}: run configuration is not a JSON object")
    return TrainConfig.from_dict(values)


# ---------------------------------------------------------------------------------------------
# the per-step log


class StepLog:
    """Append-only per-step log (CSV with a header line, or JSON lines).

    Rows are buffered in memory and written by :meth:`flush`, which returns the file's byte length:
    a checkpoint stores it, and :meth:`open` with that offset cuts off whatever was written after
    the checkpoint (so a resumed run neither loses nor duplicates steps)."""

    def __init__(self, path: Path, fmt: str, offset: int | None = None) -> None:
        self.path = Path(path)
        self.fmt = fmt
        self._rows: list[str] = []
        if offset is None:
            self._fh = open(self.path, "w", encoding="utf-8", newline="")
            if fmt == "csv":
                self._fh.write(",".join(LOG_COLUMNS) + "\n")
        else:
            if not self.path.is_file():
                raise SupsafeError(f"{self.path}: the checkpoint's log is missing; cannot resume")
            size = self.path.stat().st_size
            if size < offset:
                raise SupsafeError(
                    f"{self.path}: the log is shorter ({size} bytes) than the checkpoint recorded ({offset}); "
                    "cannot resume without losing steps"
                )
            with open(self.path, "r+b") as fh:
                fh.truncate(offset)
            self._fh = open(self.path, "a", encoding="utf-8", newline="")

    def add(self, values: tuple) -> None:
        if self.fmt == "csv":
            self._rows.append(",".join(_fmt(v) for v in values))
        else:
            self._rows.append(json.dumps(dict(zip(LOG_COLUMNS, (_json_value(v) for v in values)))))

    def flush(self) -> int:
        if self._rows:
            self._fh.write("\n".join(self._rows) + "\n")
            self._rows.clear()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return self._fh.tell()

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(round(v, 6)) if math.isfinite(v) else "nan"
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


def _json_value(v):
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    return v


_INT_COLUMNS = {"step", "episode", "intervened", "terminated", "truncated", "collision", "laps"}


def read_log(path: str | Path) -> dict:
    """A run's per-step log as a dict of numpy arrays (``status`` as strings)."""
    path = Path(path)
    if path.is_dir():
        for fmt in LOG_FORMATS:
            candidate = path / f"log.{fmt}"
            if candidate.is_file():
                path = candidate
                break
        else:
            raise SupsafeError(f"{path}: no log.csv or log.jsonl in this run directory")
    if not path.is_file():
        raise SupsafeError(f"{path}: log not found")
    cols: dict[str, list] = {c: [] for c in LOG_COLUMNS}
    with open(path, encoding="utf-8") as fh:
        if path.suffix == ".csv":
            header = fh.readline().strip().split(",")
            if tuple(header) != LOG_COLUMNS:
                raise SupsafeError(f"{path}: unexpected log header {header}")
            for line in fh:
                parts = line.rstrip("\n").split(",")
                if len(parts) != len(LOG_COLUMNS):
                    raise SupsafeError(f"{path}: malformed log line {line.strip()!r}")
                for c, p in zip(LOG_COLUMNS, parts):
                    cols[c].append(p)
        else:
            for line in fh:
                if line.strip():
                    row = json.loads(line)
                    for c in LOG_COLUMNS:
                        cols[c].append(row[c])
    out = {}
    for c, values in cols.items():
        if c == "status":
            out[c] = np.array(values, dtype=str)
        elif c in _INT_COLUMNS:
            out[c] = np.array(values, dtype=np.int64)
        else:
            out[c] = np.array([np.nan if v in (None, "nan") else float(v) for v in values], dtype=np.float64)
    return out


# ---------------------------------------------------------------------------------------------
# progress and tensorboard


class _Progress:
    def __init__(self, total: int, initial: int, enabled: bool, desc: str) -> None:
        self._bar = None
        self._enabled = enabled
        self._total = total
        self._last_print = time.monotonic()
        self._n = initial
        self._desc = desc
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._bar = tqdm(total=total, initial=initial, desc=desc, unit="step", mininterval=0.5,
                         dynamic_ncols=True, file=sys.stderr)

    def update(self, n: int, **postfix) -> None:
        self._n += n
        if not self._enabled:
            return
        if self._bar is not None:
            self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(n)
        elif time.monotonic() - self._last_print > 5.0 or self._n >= self._total:
            self._last_print = time.monotonic()
            extra = " ".join(f"{k}={v}" for k, v in postfix.items())
            print(f"{self._desc}: {self._n}/{self._total} steps {extra}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _tensorboard_writer(config: TrainConfig, out: Path | None):
    if out is None or not config.tensorboard:
        return None
    try:
        import tensorboard  # noqa: F401 - torch's SummaryWriter needs it
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=str(out / _TB_DIR))


# ---------------------------------------------------------------------------------------------
# run directory


def _prepare_out_dir(config: TrainConfig, resume: bool, force: bool) -> Optional[Path]:
    if config.out_dir is None:
        if resume:
            raise SupsafeError("resume needs an output directory")
        return None
    out = Path(config.out_dir)
    if resume and force:
        raise SupsafeError("choose either resume or force, not both")
    files = run_files(out, config.log_format)
    if resume:
        if not files["config"].is_file():
            raise SupsafeError(f"{out}: nothing to resume (no {_CONFIG_FILE})")
        saved = load_run_config(out)
        for name in ("map", "method", "seed", "schedule", "car_period", "kernel_profile", "log_format",
                     "baseline_max_episode_steps", "select_every", "select_laps", "select_lap_fraction",
                     "select_with_supervisor", "exploration_noise_final", "update_every"):
            if getattr(saved, name) != getattr(config, name):
                raise SupsafeError(
                    f"{out}: cannot resume: the run was started with {name}={getattr(saved, name)!r}, "
                    f"not {getattr(config, name)!r}"
                )
        if saved.td3 != config.td3:
            raise SupsafeError(f"{out}: cannot resume: the run was started with other TD3 settings")
        return out
    if out.exists():
        if not out.is_dir():
            raise SupsafeError(f"{out}: exists and is not a directory")
        if any(out.iterdir()):
            if not force:
                raise SupsafeError(f"{out}: output directory exists (use --resume to continue it or --force to replace it)")
            _clear_run_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _clear_run_dir(out: Path) -> None:
    """Remove what a run writes (and nothing else), so --force cannot delete unrelated files."""
    known = set(run_files(out, "csv").values()) | set(run_files(out, "jsonl").values())
    known |= set(out.glob("eval*.json")) | set(out.glob("eval*_laps.npz"))  # written by evaluate_run
    for p in known:
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    leftover = [p.name for p in out.iterdir()]
    if leftover:
        raise SupsafeError(
            f"{out}: --force only replaces a previous run; it also holds {', '.join(sorted(leftover)[:5])}"
        )


# ---------------------------------------------------------------------------------------------
# environment


def make_training_env(config: TrainConfig, track_map=None, supervisor=None, kernel=None):
    """The environment a run trains on, wrapped for its method; returns ``(env, supervisor)``.
    ``kernel`` (a loaded :class:`~supsafe._core.ViabilityKernel`) saves loading it again."""
    from ..sim.env import F1TenthEnv
    from ..track.maps import load_map
    from ..sim.wrappers import BaselineReward, SupervisorWrapper

    if track_map is None:
        track_map = load_map(config.map, require_centerline=True)
    # No time limit: a supervised car drives on for the whole run, and the baseline's episodes are
    # truncated by its wrapper.
    env = F1TenthEnv(track_map=track_map, time_limit=None)
    if config.method == "supervisor":
        if supervisor is None:
            from ..safety.supervisor import make_supervisor

            supervisor = make_supervisor(
                track_map, kernel, profile=config.kernel_profile, cache_dir=config.kernel_cache_dir
            )
        env = SupervisorWrapper(env, supervisor)
    else:
        env = BaselineReward(env, max_episode_steps=config.baseline_max_episode_steps)
    return env, supervisor


def make_validator(config: TrainConfig, track_map=None, kernel=None):
    """The :class:`~supsafe.rl.evaluation.Validator` of a run's agent selection: its own environment
    (and its own supervisor, so validation never touches the training car's state), the run's
    seed, ``select_laps`` laps, with or without the supervisor as the config says."""
    from ..sim.env import F1TenthEnv
    from .evaluation import Validator
    from ..track.maps import load_map

    if track_map is None:
        track_map = load_map(config.map, require_centerline=True)
    supervisor = None
    if config.validates_with_supervisor:
        from ..safety.supervisor import make_supervisor

        supervisor = make_supervisor(track_map, kernel, profile=config.kernel_profile,
                                     cache_dir=config.kernel_cache_dir)
    env = F1TenthEnv(track_map=track_map, time_limit=None)  # the validator applies its own limit
    return Validator(env, track_map, supervisor, laps=config.select_laps, seed=int(config.seed),
                     time_limit_s=config.eval_time_limit_s, lap_fraction=config.select_lap_fraction)


def _default_env(config: TrainConfig, selection: bool):
    """The training environment and, when ``selection``, the validator, sharing one kernel."""
    from ..track.maps import load_map

    track_map = load_map(config.map, require_centerline=True)
    kernel = None
    if config.method == "supervisor" or (selection and config.validates_with_supervisor):
        from ..safety.supervisor import get_kernel

        kernel, _ = get_kernel(track_map, profile=config.kernel_profile, cache_dir=config.kernel_cache_dir)
    env, _ = make_training_env(config, track_map, kernel=kernel)
    validator = make_validator(config, track_map, kernel) if selection else None
    return env, validator


class _Selection:
    """Agent selection over a run (see the module docstring): the rounds so far and the best
    candidate's actor parameters."""

    def __init__(self, validator) -> None:
        self.validator = validator
        self.history: list[dict] = []
        self.best: dict | None = None
        self.best_params = None
        self.wall_s = 0.0

    @staticmethod
    def _key(entry: dict) -> tuple:
        from .evaluation import Validator

        # Ties go to the later snapshot (trained on more), then to the target actor (smoother).
        return Validator.rank(entry) + (entry["step"], entry["actor"] == "target")

    def round(self, agent, step: int) -> list[dict]:
        started = time.perf_counter()
        entries = []
        for which in ("online", "target"):
            params = agent.actor_params(which)
            policy = agent.with_actor(params)
            entry = {"step": int(step), "actor": which, **self.validator.score(lambda o, p=policy: p.act(o))}
            entries.append(entry)
            self.history.append(entry)
            if self.best is None or self._key(entry) > self._key(self.best):
                self.best, self.best_params = entry, params
        self.wall_s += time.perf_counter() - started
        return entries

    def state(self) -> dict:
        return {"history": self.history, "best": self.best, "best_params": self.best_params, "wall_s": self.wall_s}

    def restore(self, state: dict) -> None:
        import torch

        self.history = list(state["history"])
        self.best = state["best"]
        self.best_params = None if state["best_params"] is None else torch.as_tensor(state["best_params"])
        self.wall_s = float(state["wall_s"])


# ---------------------------------------------------------------------------------------------
# the loop


@dataclass
class _Counters:
    step: int = 0
    episode: int = 0
    crashes: int = 0
    interventions: int = 0
    no_safe_action: int = 0
    laps: int = 0
    updates: int = 0
    reward_sum: float = 0.0
    wall_s: float = 0.0


def train(
    config: TrainConfig,
    *,
    resume: bool = False,
    force: bool = False,
    env=None,
    validator=None,
    callback: Callable[[int, dict], None] | None = None,
) -> dict:
    """Train one agent; returns the summary (also written to ``summary.json``).

    ``resume`` continues the run in ``config.out_dir`` from its last checkpoint (to ``config.steps``
    in all); ``force`` replaces a previous run there. ``env`` overrides the environment (already
    wrapped for the method); with agent selection on, a given ``env`` needs a ``validator``
    (:class:`~supsafe.rl.evaluation.Validator`; built from the config when ``env`` is not given).
    ``callback(step, info)`` is called after every step (tests use it to interrupt a run).

    Summary keys: ``steps``, ``training_crashes``, ``interventions``, ``no_safe_action``, ``laps``,
    ``episodes``, ``updates``, ``reward_sum``, ``wall_s`` (all segments of a resumed run) and the
    run's ``map``, ``method``, ``seed``, ``out_dir``; ``selection`` (None when off: the selected
    round's step, actor and validation score, the rounds run, their wall time) and
    ``selection_history`` (every candidate's score). ``agent`` is the resulting
    :class:`~supsafe.rl.td3.TD3` (the selected one when selection is on) and ``last_agent`` the agent
    trained last (neither in ``summary.json``).
    """
    from .checkpoint import load_checkpoint, save_checkpoint
    from .td3 import TD3

    config.validate()
    selecting = config.select_every > 0
    if selecting and env is not None and validator is None:
        raise SupsafeError("agent selection (select_every > 0) with a given env needs a validator "
                           "(supsafe.rl.evaluation.Validator), or set select_every=0")
    out = _prepare_out_dir(config, resume, force)
    files = run_files(out, config.log_format) if out is not None else None
    if env is None:
        env, built = _default_env(config, selecting)
        validator = validator or built
    selection = _Selection(validator) if selecting else None
    obs_dim = int(np.prod(env.observation_space.shape))
    act_dim = int(np.prod(env.action_space.shape))
    max_steer = float(getattr(env.unwrapped, "max_steer", 0.4))

    counters = _Counters()
    if resume and files["checkpoint"].is_file():
        ckpt = load_checkpoint(files["checkpoint"], obs_dim=obs_dim, act_dim=act_dim,
                               torch_threads=config.td3.torch_threads)
        agent, buffer = ckpt.agent, ckpt.buffer
        if buffer is None:
            raise SupsafeError(f"{files['checkpoint']}: checkpoint has no replay buffer; cannot resume")
        extra = ckpt.extra
        counters = _Counters(**extra["counters"])
        log = StepLog(files["log"], config.log_format, offset=int(extra["log_bytes"]))
        env.reset(seed=int(config.seed))  # builds the episode machinery; the state is then restored
        _restore_env(env, extra["env"])
        if selection is not None and extra.get("selection") is not None:
            selection.restore(extra["selection"])
        obs = np.asarray(extra["obs"], dtype=np.float32)
        needs_reset = bool(extra["needs_reset"])
    else:
        if resume and files["log"].is_file():
            raise SupsafeError(
                f"{out}: the run has a log but no checkpoint; it cannot be resumed (use --force to restart)"
            )
        agent = TD3(obs_dim, act_dim, config.agent_config())
        buffer = agent.make_buffer(min(config.td3.buffer_size, max(config.steps, 1)))
        log = None
        if out is not None:
            files["config"].write_text(json.dumps(config.to_dict(), indent=2) + "\n", encoding="utf-8")
            log = StepLog(files["log"], config.log_format)
        obs, _ = env.reset(seed=int(config.seed))
        needs_reset = False
    if log is None and out is not None:
        log = StepLog(files["log"], config.log_format)

    writer = _tensorboard_writer(config, out)
    bar = _Progress(config.steps, counters.step, config.progress, f"train {config.method}")
    learning_starts = config.td3.learning_starts
    car = config.schedule == "car"
    period = config.car_period
    supervised = config.method == "supervisor"
    started = time.perf_counter()
    wall_before = counters.wall_s
    window_reward = 0.0
    window_interventions = 0
    pending_bar = 0

    def checkpoint() -> None:
        counters.wall_s = wall_before + (time.perf_counter() - started)
        log_bytes = log.flush() if log is not None else 0
        extra = {
            "counters": dataclasses.asdict(counters),
            "log_bytes": log_bytes,
            "env": _snapshot_env(env),
            "obs": np.asarray(obs, dtype=np.float32),
            "needs_reset": needs_reset,
            "selection": None if selection is None else selection.state(),
        }
        save_checkpoint(files["checkpoint"], agent, buffer=buffer, extra=extra)

    try:
        while counters.step < config.steps:
            t = counters.step
            if needs_reset:
                obs, _ = env.reset()
                needs_reset = False
            action = (agent.random_action() if t < learning_starts
                      else agent.act(obs, explore=True, noise=config.exploration_noise_at(t)))
            next_obs, reward, terminated, truncated, info = env.step(action)
            buffer.add(obs, action, reward, next_obs, terminated)
            reward = float(reward)
            collision = bool(info.get("collision", False))
            intervened = bool(info.get("intervened", False))
            counters.crashes += collision
            counters.interventions += intervened
            counters.no_safe_action += info.get("supervisor_status") == "no_safe_action"
            counters.laps += int(info.get("lap_completed", False))
            counters.reward_sum += reward
            window_reward += reward
            window_interventions += intervened
            if log is not None:
                agent_action = info.get("agent_action", action)
                applied = info.get("applied_action", action)
                pose = info.get("pose", (math.nan, math.nan, math.nan))
                log.add((
                    t, counters.episode,
                    float(agent_action[0]) * max_steer, float(applied[0]) * max_steer,
                    float(info.get("applied_speed", info.get("speed_command", math.nan))),
                    int(intervened), info.get("supervisor_status", ""), reward,
                    int(terminated), int(truncated), int(collision),
                    float(pose[0]), float(pose[1]), float(pose[2]), float(info.get("speed", math.nan)),
                    int(info.get("laps", 0)), float(info.get("progress", math.nan)),
                ))
            obs = next_obs
            if terminated or truncated:
                counters.episode += 1
                needs_reset = True
            counters.step = t + 1
            if t + 1 > learning_starts:
                if not car:
                    if (t + 1) % config.update_every == 0:
                        stats = agent.update(buffer, 1)
                        counters.updates += 1
                    else:
                        stats = None
                elif (t + 1) % period == 0:
                    stats = agent.update(buffer, period)
                    counters.updates += period
                else:
                    stats = None
                if writer is not None and stats is not None and counters.updates % 100 < (period if car else 1):
                    writer.add_scalar("loss/critic", stats["critic_loss"], t)
                    if not math.isnan(stats["actor_loss"]):
                        writer.add_scalar("loss/actor", stats["actor_loss"], t)
            if (t + 1) % 20 == 0:
                if writer is not None:
                    writer.add_scalar("reward_per_20_steps", window_reward, t)
                    if supervised:
                        writer.add_scalar("interventions_per_20_steps", window_interventions, t)
                window_reward = 0.0
                window_interventions = 0
            pending_bar += 1
            if pending_bar >= 50 or counters.step == config.steps:
                bar.update(pending_bar, crashes=counters.crashes, interventions=counters.interventions)
                pending_bar = 0
            if selection is not None and t + 1 > learning_starts and (
                (t + 1) % config.select_every == 0 or t + 1 == config.steps
            ):
                for entry in selection.round(agent, t + 1):
                    if writer is not None:
                        writer.add_scalar(f"selection/clean_laps_{entry['actor']}", entry["clean_laps"], t)
                        writer.add_scalar(f"selection/interventions_per_lap_{entry['actor']}",
                                          entry["interventions_per_lap"], t)
            if callback is not None:
                callback(t, info)
            if out is not None and (t + 1) % config.checkpoint_every == 0 and t + 1 < config.steps:
                checkpoint()
    except BaseException:
        # Keep what was logged (a resume cuts the log back to the last checkpoint anyway).
        if log is not None:
            log.close()
        raise
    finally:
        bar.close()
        if writer is not None:
            writer.close()

    counters.wall_s = wall_before + (time.perf_counter() - started)
    summary = {
        "steps": counters.step,
        "training_crashes": counters.crashes,
        "interventions": counters.interventions,
        "no_safe_action": counters.no_safe_action,
        "laps": counters.laps,
        "episodes": counters.episode,
        "updates": counters.updates,
        "reward_sum": counters.reward_sum,
        "wall_s": counters.wall_s,
        "map": os.fspath(config.map),
        "method": config.method,
        "seed": int(config.seed),
        "out_dir": None if out is None else str(out),
        "selection": None,
        "selection_history": [],
    }
    result = agent
    if selection is not None:
        best = selection.best
        summary["selection_history"] = selection.history
        summary["selection"] = {
            "every": config.select_every, "laps": config.select_laps,
            "with_supervisor": config.validates_with_supervisor, "rounds": len(selection.history) // 2,
            "wall_s": selection.wall_s,
            **({"step": None, "actor": "online", "score": None} if best is None else
               {"step": best["step"], "actor": best["actor"],
                "score": {k: v for k, v in best.items() if k not in ("step", "actor")}}),
        }
        if selection.best_params is not None:
            result = agent.with_actor(selection.best_params)
    if out is not None:
        checkpoint()
        log.close()
        result.save(files["agent"], extra={"summary": summary, "config": config.to_dict()})
        if selection is not None:
            agent.save(files["agent_last"], extra={"summary": summary, "config": config.to_dict()})
        files["summary"].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    summary["agent"] = result
    summary["last_agent"] = agent
    return summary


def _snapshot_env(env) -> dict:
    from ..sim.wrappers import snapshot_env

    return snapshot_env(env)


def _restore_env(env, snap: dict) -> None:
    from ..sim.wrappers import restore_env

    restore_env(env, snap)
