"""Normalise, supervise, apply: the one step that turns an agent's action into the command the car
drives, used by the supervised wrapper, the evaluation and the online trainer alike.

The agent acts in normalised steering (element 0 of its action, in [-1, 1], times ``max_steer``
radians) and, when it chooses its speed, a speed in m/s (the environment maps its action's speed
entry, :func:`supsafe.sim.env_options.speed_of_action`); the supervisor checks that command from the
car's true state — at the kernel's constant speed for a constant-speed kernel, at the agent's speed
(clamped to [0, top]) for a kernel with speed modes (``supervisor.speed_modes``) — and returns what to
apply: the agent's own command when it is safe, its fallback otherwise.

What counts as an intervention (reward -1 in the supervised reformulation, the counters, the online
trainer's command source): every status but ``"safe"``, i.e. whenever the applied command is not
exactly the agent's — a fallback, a stop, an invalid (NaN/inf) input, and also the agent's action
merely *changed* to what the check certifies (fallback ``"clamped"``: steering beyond ``max_steer``,
or a requested speed other than the kernel's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core

__all__ = ["STATUS_NAMES", "FALLBACK_NAMES", "SupervisedAction", "supervise_action"]

#: Supervisor status -> the name used in logs and ``info`` dicts: the enum's own names in lower case
#: (``"safe"``, ``"intervened"``, ``"no_safe_action"``, ``"invalid_input"``), so a status added in C++
#: cannot be missing here.
STATUS_NAMES = {value: name.lower() for name, value in _core.SupervisorStatus.__members__.items()}
#: Supervisor fallback -> its name in logs and ``info`` dicts (``"none"``, ``"pure_pursuit"``,
#: ``"nearest_mode"``, ``"continue"``, ``"stop"``, ``"clamped"``).
FALLBACK_NAMES = {value: name.lower() for name, value in _core.Fallback.__members__.items()}


@dataclass(frozen=True)
class SupervisedAction:
    """One supervised step: what the agent asked for and what is applied."""

    agent_steer: float  #: the agent's normalised steering, clipped to [-1, 1] (NaN when it gave no finite number)
    agent_speed: float  #: the speed the agent asked for [m/s] (the supervisor's own when it asked for none)
    steer: float  #: applied steering [rad]
    speed: float  #: applied speed [m/s]
    status: str  #: "safe", "intervened", "no_safe_action" or "invalid_input"
    intervened: bool  #: True for every status but "safe": the applied command is not the agent's
    fallback: str  #: which fallback produced the command ("none" when the agent's own command is applied)
    decision: _core.Decision  #: the supervisor's raw decision


def normalised_steer(action) -> float:
    """Element 0 of an agent's action clipped to [-1, 1]; a non-finite value becomes NaN, which the
    supervisor refuses (it never applies a command it cannot check)."""
    value = float(np.asarray(action).reshape(-1)[0])
    return min(max(value, -1.0), 1.0) if math.isfinite(value) else math.nan


def supervise_action(supervisor, state, action, *, max_steer: float, speed: float | None = None) -> SupervisedAction:
    """Check the agent's normalised ``action`` with ``supervisor`` (a :class:`supsafe._core.Supervisor`)
    from the car's true 7-D ``state``; ``max_steer`` [rad] scales it. ``speed`` [m/s] is a speed the
    agent asked for; ``None`` (an agent that does not choose its speed) asks for the supervisor's own
    (the constant speed, or a speed kernel's top). With a constant-speed kernel a requested speed other
    than the kernel's is applied as the kernel's and reported as changed; with speed modes the speed
    is checked as asked, clamped (and reported as changed) outside [0, top]."""
    agent = normalised_steer(action)
    asked = float(supervisor.speed) if speed is None else float(speed)
    decision = supervisor.supervise(state, agent * max_steer, asked)
    return SupervisedAction(
        agent_steer=agent,
        agent_speed=asked,
        steer=float(decision.steer),
        speed=float(decision.speed),
        status=STATUS_NAMES[decision.status],
        intervened=bool(decision.intervened),
        fallback=FALLBACK_NAMES[decision.fallback],
        decision=decision,
    )
