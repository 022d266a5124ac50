"""Normalise, supervise, apply: the one step that turns an agent's action into the command the car
drives, used by the supervised wrapper, the evaluation and the online trainer alike.

The agent acts in normalised steering (element 0 of its action, in [-1, 1], times ``max_steer``
radians); the supervisor checks that steering at the constant driving ``speed`` from the car's true
state and returns what to apply — the agent's own command when it is safe, its fallback otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core

__all__ = ["STATUS_NAMES", "FALLBACK_NAMES", "SupervisedAction", "supervise_action"]

#: Supervisor status -> the name used in logs and ``info`` dicts.
STATUS_NAMES = {
    _core.SupervisorStatus.SAFE: "safe",
    _core.SupervisorStatus.INTERVENED: "intervened",
    _core.SupervisorStatus.NO_SAFE_ACTION: "no_safe_action",
}
#: Supervisor fallback -> its name in logs and ``info`` dicts.
FALLBACK_NAMES = {
    _core.Fallback.NONE: "none",
    _core.Fallback.PURE_PURSUIT: "pure_pursuit",
    _core.Fallback.NEAREST_MODE: "nearest_mode",
    _core.Fallback.CONTINUE: "continue",
    _core.Fallback.STOP: "stop",
}


@dataclass(frozen=True)
class SupervisedAction:
    """One supervised step: what the agent asked for and what is applied."""

    agent_steer: float  #: the agent's normalised steering, clipped to [-1, 1] (NaN when it gave no finite number)
    steer: float  #: applied steering [rad]
    speed: float  #: applied speed [m/s]
    status: str  #: "safe", "intervened" or "no_safe_action"
    intervened: bool
    fallback: str  #: which fallback produced the command ("none" when the agent's own command is applied)
    decision: _core.Decision  #: the supervisor's raw decision


def normalised_steer(action) -> float:
    """Element 0 of an agent's action clipped to [-1, 1]; a non-finite value becomes NaN, which the
    supervisor refuses (it never applies a command it cannot check)."""
    value = float(np.asarray(action).reshape(-1)[0])
    return min(max(value, -1.0), 1.0) if math.isfinite(value) else math.nan


def supervise_action(supervisor, state, action, *, max_steer: float, speed: float) -> SupervisedAction:
    """Check the agent's normalised ``action`` with ``supervisor`` (a :class:`supsafe._core.Supervisor`)
    from the car's true 7-D ``state``, at the driving ``speed`` [m/s]; ``max_steer`` [rad] scales it."""
    agent = normalised_steer(action)
    decision = supervisor.supervise(state, agent * max_steer, speed)
    return SupervisedAction(
        agent_steer=agent,
        steer=float(decision.steer),
        speed=float(decision.speed),
        status=STATUS_NAMES[decision.status],
        intervened=bool(decision.intervened),
        fallback=FALLBACK_NAMES[decision.fallback],
        decision=decision,
    )
