"""What runs beside the training loop, as callbacks (stable-baselines3's shape): progress, TensorBoard
scalars, agent selection, checkpoints, and a caller's own function.

:func:`supsafe.rl.training.train` keeps the run's state in a :class:`RunState` and calls, in order,
each callback's :meth:`Callback.on_training_start`, :meth:`Callback.on_step` after every environment
step, and :meth:`Callback.on_training_end`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import SupsafeError
from ..logs.mcap_step_log import McapStepLog
from ..sim.wrappers import snapshot_env
from .evaluation import Validator
from .step_log import StepLog
from .train_config import TrainConfig

__all__ = ["Counters", "RunState", "Callback", "CallbackList", "ProgressBar", "TensorboardScalars",
           "AgentSelection", "Checkpointing", "StepFunction"]


@dataclass
class Counters:
    """A run's running totals (kept in checkpoints, so a resumed run continues them)."""

    step: int = 0
    episode: int = 0
    crashes: int = 0
    interventions: int = 0
    no_safe_action: int = 0
    laps: int = 0
    updates: int = 0
    reward_sum: float = 0.0
    wall_s: float = 0.0


@dataclass
class RunState:
    """What the training loop holds, as callbacks see it."""

    config: TrainConfig
    agent: Any  #: the :class:`~supsafe.rl.td3.TD3` being trained
    buffer: Any  #: its :class:`~supsafe.rl.replay_buffer.ReplayBuffer`
    env: Any  #: the wrapped training environment
    obs: np.ndarray  #: the observation the next step acts on
    needs_reset: bool = False  #: the last step ended an episode
    counters: Counters = field(default_factory=Counters)
    log: StepLog | McapStepLog | None = None
    files: dict | None = None  #: :func:`~supsafe.rl.run_dir.run_files` (None: nothing on disk)
    out_dir: Path | None = None
    reward: float = 0.0  #: the latest step's reward
    intervened: bool = False  #: whether the supervisor replaced the latest step's action
    stats: dict | None = None  #: the losses of the updates run after the latest step (None: none ran)
    writer: Any = None  #: a TensorBoard ``SummaryWriter`` (None: off)
    selection: AgentSelection | None = None
    wall_before: float = 0.0  #: wall time of earlier segments of a resumed run
    started: float = field(default_factory=time.perf_counter)

    def update_wall(self) -> None:
        self.counters.wall_s = self.wall_before + (time.perf_counter() - self.started)


class Callback:
    """A hook of the training loop; the default methods do nothing."""

    def on_training_start(self, run: RunState) -> None:
        pass

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        """After environment step ``t`` (0-based) and the updates it allowed."""

    def on_training_end(self, run: RunState) -> None:
        """After the last step, and also when the loop stops on an exception."""


class CallbackList(Callback):
    """Callbacks called in order (None entries are skipped)."""

    def __init__(self, callbacks: Sequence[Callback | None]) -> None:
        self.callbacks = [c for c in callbacks if c is not None]

    def on_training_start(self, run: RunState) -> None:
        for c in self.callbacks:
            c.on_training_start(run)

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        for c in self.callbacks:
            c.on_step(run, t, info)

    def on_training_end(self, run: RunState) -> None:
        for c in self.callbacks:
            c.on_training_end(run)


# ---------------------------------------------------------------------------------------------
# progress and TensorBoard


class _Bar:
    """tqdm when installed (an optional dependency, imported here), else a plain line on stderr."""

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


class ProgressBar(Callback):
    """A progress bar (tqdm when installed, else a line on stderr every few seconds), refreshed
    every 50 steps."""

    def __init__(self, enabled: bool, desc: str) -> None:
        self.enabled, self.desc = enabled, desc
        self._bar: _Bar | None = None
        self._pending = 0

    def on_training_start(self, run: RunState) -> None:
        self._bar = _Bar(run.config.steps, run.counters.step, self.enabled, self.desc)

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        c = run.counters
        self._pending += 1
        if self._bar is not None and (self._pending >= 50 or c.step == run.config.steps):
            self._bar.update(self._pending, crashes=c.crashes, interventions=c.interventions)
            self._pending = 0

    def on_training_end(self, run: RunState) -> None:
        if self._bar is not None:
            self._bar.close()


def tensorboard_writer(log_dir: Path):
    """A TensorBoard ``SummaryWriter`` on ``log_dir``, or None when tensorboard is not installed."""
    try:
        import tensorboard  # noqa: F401 - optional; torch's SummaryWriter needs it
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=str(log_dir))


class TensorboardScalars(Callback):
    """Losses (every 100 updates), and reward (and interventions, supervised) per 20 steps, to
    ``run.writer``."""

    def __init__(self) -> None:
        self._reward = 0.0
        self._interventions = 0

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        writer, stats = run.writer, run.stats
        cfg = run.config
        per_round = cfg.car_period if cfg.schedule == "paper" else 1
        if writer is not None and stats is not None and run.counters.updates % 100 < per_round:
            writer.add_scalar("loss/critic", stats["critic_loss"], t)
            if not np.isnan(stats["actor_loss"]):
                writer.add_scalar("loss/actor", stats["actor_loss"], t)
        self._reward += run.reward
        self._interventions += run.intervened
        if (t + 1) % 20 == 0:
            if writer is not None:
                writer.add_scalar("reward_per_20_steps", self._reward, t)
                if cfg.method == "supervisor":
                    writer.add_scalar("interventions_per_20_steps", self._interventions, t)
            self._reward = 0.0
            self._interventions = 0

    def on_training_end(self, run: RunState) -> None:
        if run.writer is not None:
            run.writer.close()


# ---------------------------------------------------------------------------------------------
# agent selection


class AgentSelection(Callback):
    """Agent selection over a run (see :mod:`supsafe.rl.training`): every ``select_every`` steps
    after ``learning_starts``, and at the last step, the online and the target actor drive the
    validator's laps; the best-ranked candidate's actor parameters are kept."""

    def __init__(self, validator: Validator, config: TrainConfig) -> None:
        self.validator = validator
        self.every = int(config.select_every)
        self.learning_starts = int(config.td3.learning_starts)
        self.steps = int(config.steps)
        self.history: list[dict] = []
        self.best: dict | None = None
        self.best_params = None
        self.wall_s = 0.0

    @staticmethod
    def key(entry: dict) -> tuple:
        """Sort key of a candidate (larger is better)."""
        # Ties go to the later snapshot (trained on more), then to the target actor (smoother).
        return Validator.rank(entry) + (entry["step"], entry["actor"] == "target")

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        if t + 1 > self.learning_starts and ((t + 1) % self.every == 0 or t + 1 == self.steps):
            for entry in self.round(run.agent, t + 1):
                if run.writer is not None:
                    run.writer.add_scalar(f"selection/clean_laps_{entry['actor']}", entry["clean_laps"], t)
                    run.writer.add_scalar(f"selection/interventions_per_lap_{entry['actor']}",
                                          entry["interventions_per_lap"], t)

    def round(self, agent, step: int) -> list[dict]:
        """Score both candidate actors of ``agent`` at ``step``; returns their entries."""
        started = time.perf_counter()
        entries = []
        for which in ("online", "target"):
            params = agent.actor_params(which)
            policy = agent.with_actor(params)
            entry = {"step": int(step), "actor": which, **self.validator.score(policy.act)}
            entries.append(entry)
            self.history.append(entry)
            if self.best is None or self.key(entry) > self.key(self.best):
                self.best, self.best_params = entry, params
        self.wall_s += time.perf_counter() - started
        return entries

    def state(self) -> dict:
        return {"history": self.history, "best": self.best, "best_params": self.best_params, "wall_s": self.wall_s}

    def restore(self, state: dict) -> None:
        import torch  # the agent's dependency; this module imports without it

        self.history = list(state["history"])
        self.best = state["best"]
        self.best_params = None if state["best_params"] is None else torch.as_tensor(state["best_params"])
        self.wall_s = float(state["wall_s"])

    def summary(self, config: TrainConfig) -> dict:
        """The ``selection`` entry of a run's summary."""
        best = self.best
        return {
            "every": config.select_every, "laps": config.select_laps,
            "with_supervisor": config.validates_with_supervisor, "rounds": len(self.history) // 2,
            "wall_s": self.wall_s,
            **({"step": None, "actor": "online", "score": None} if best is None else
               {"step": best["step"], "actor": best["actor"],
                "score": {k: v for k, v in best.items() if k not in ("step", "actor")}}),
        }


# ---------------------------------------------------------------------------------------------
# checkpoints and the caller's function


class Checkpointing(Callback):
    """``checkpoint.pt`` every ``checkpoint_every`` steps (not at the last: the run's end writes it):
    the agent, the replay buffer and everything the loop needs to continue exactly (counters, the
    log's length, the environment's state, the observation, the selection so far)."""

    def __init__(self, every: int, steps: int) -> None:
        self.every, self.steps = int(every), int(steps)

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        if run.out_dir is not None and (t + 1) % self.every == 0 and t + 1 < self.steps:
            self.save(run)

    @staticmethod
    def save(run: RunState) -> None:
        if run.files is None:
            raise SupsafeError("a run without an output directory has no checkpoint to write")
        run.update_wall()
        log_bytes = run.log.flush() if run.log is not None else 0
        extra = {
            "counters": dataclasses.asdict(run.counters),
            "log_bytes": log_bytes,
            "env": snapshot_env(run.env),
            "obs": np.asarray(run.obs, dtype=np.float32),
            "needs_reset": run.needs_reset,
            "selection": None if run.selection is None else run.selection.state(),
        }
        run.agent.save(run.files["checkpoint"], buffer=run.buffer, extra=extra)


class StepFunction(Callback):
    """A caller's ``fn(step, info)`` after every step (tests use it to interrupt a run)."""

    def __init__(self, fn: Callable[[int, dict], None]) -> None:
        self.fn = fn

    def on_step(self, run: RunState, t: int, info: dict) -> None:
        self.fn(t, info)
