"""How the online loop drives and trains (:class:`OnlineConfig`), and what a tick sends to the car
(:class:`Command`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ..errors import SupsafeError
from ..validation import non_negative_float, non_negative_int, positive_float, positive_int

__all__ = ["SCHEDULES", "COMMAND_SOURCES", "OnlineConfig", "Command"]

#: ``"paper"``: the paper's car schedule (stop every ``paper_steps`` steps to run ``paper_updates``
#: updates; :class:`~supsafe.rl.train_config.TrainConfig` calls it ``"paper"`` too);
#: ``"continuous"``: train between ticks, never stop.
SCHEDULES = ("paper", "continuous")

#: Where a tick's command came from.
COMMAND_SOURCES = (
    "agent",           # the agent's action passed the supervisor's check
    "intervened",      # the supervisor replaced the agent's action
    "no_safe_action",  # nothing passed: the supervisor's stop
    "deadline",        # the agent was too late: the supervisor's safe action
    "watchdog",        # stale or missing scan/pose: stop
    "training_stop",   # paper schedule: stopped to train
    "invalid_input",   # NaN/inf state or action: the supervisor's stop (last: the logs store the index)
)


@dataclass(frozen=True)
class OnlineConfig:
    """How the online loop drives and trains. Times in seconds."""

    schedule: str = "continuous"
    """``"continuous"`` (train between ticks, never stop) or ``"paper"`` (stop every
    ``paper_steps`` steps to run ``paper_updates`` updates)."""
    period_s: float = 0.1
    """Control period (10 Hz)."""
    deadline_s: float = 0.02
    """Latency budget of a tick, from its start to the command: past it the supervisor's safe
    action is sent instead of the agent's."""
    watchdog_s: float = 0.2
    """Scan or pose older than this stops the car."""
    speed: float = 2.0
    """Commanded speed [m/s] (the supervisor's kernel speed)."""
    max_steer: float = 0.4
    """Normalised action 1 = this steering [rad]."""
    updates_per_tick: int = 20
    """Continuous schedule: TD3 updates granted per driving tick."""
    max_backlog_ticks: int = 2
    """Continuous schedule: granted updates not run after this many ticks' worth are dropped (the
    trainer never falls further behind the car than that)."""
    paper_steps: int = 20
    """Paper schedule: driving steps between stops."""
    paper_updates: int = 20
    """Paper schedule: updates run at each stop."""
    stop_speed: float = 0.05
    """Paper schedule: the car counts as stopped below this speed [m/s]."""
    train: bool = True
    """False: drive only (no transitions, no updates, no exploration)."""
    explore: bool = True
    """Add the agent's exploration noise while training."""
    learning_starts: int | None = None
    """Steps with uniformly random actions before the policy acts (None: the agent's
    ``TD3Config.learning_starts``)."""
    update_margin_s: float = 0.003
    """:meth:`OnlineTrainer.train_until` stops this long before its end time."""
    worker_switch_interval_s: float | None = 0.0005
    """While the background worker runs, ``sys.setswitchinterval`` is set to this (None: leave
    it): how long the worker may hold the GIL when a tick wants it."""
    log_capacity: int = 65536
    """Per-tick and per-step records kept in memory (the latest ones: 65536 ticks are 1.8 h at
    10 Hz). They live in preallocated arrays, so a long run neither grows its memory nor gives the
    garbage collector more objects to scan; counters cover the whole run."""

    def validate(self) -> OnlineConfig:
        if self.schedule not in SCHEDULES:
            raise SupsafeError(f"unknown schedule {self.schedule!r} (expected one of: {', '.join(SCHEDULES)})")
        for name in ("period_s", "deadline_s", "watchdog_s", "max_steer", "stop_speed", "update_margin_s"):
            positive_float(f"OnlineConfig.{name}", getattr(self, name))
        non_negative_float("OnlineConfig.speed", self.speed)
        non_negative_int("OnlineConfig.updates_per_tick", self.updates_per_tick)
        for name in ("max_backlog_ticks", "paper_steps", "paper_updates", "log_capacity"):
            positive_int(f"OnlineConfig.{name}", getattr(self, name))
        if self.learning_starts is not None:
            non_negative_int("OnlineConfig.learning_starts", self.learning_starts)
        if self.worker_switch_interval_s is not None:
            positive_float("OnlineConfig.worker_switch_interval_s", self.worker_switch_interval_s)
        if self.deadline_s >= self.period_s:
            raise SupsafeError(
                f"OnlineConfig.deadline_s ({self.deadline_s}) must be shorter than period_s ({self.period_s})")
        return self

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Command:
    """What a tick sends to the car."""

    steer: float            #: [rad]
    speed: float            #: [m/s]
    source: str             #: one of :data:`COMMAND_SOURCES`
    agent_steer: float = math.nan  #: the agent's steering when it acted [rad]
    latency_s: float = 0.0  #: from the tick's start to this command
    tick: int = 0           #: tick index

    @property
    def stop(self) -> bool:
        return self.speed == 0.0
