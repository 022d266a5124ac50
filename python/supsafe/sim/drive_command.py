"""An explicit (steering, speed) command as an action, so that a wrapper can drive the car through
the wrapper chain: any wrapper that does not inspect actions (a ``TimeLimit``, a recorder) passes it
on and sees the step, where reaching into ``env.unwrapped`` would skip them.

:class:`~supsafe.sim.env.F1TenthEnv` (and the envs built on it) accept a :class:`DriveCommand`
wherever ``step()`` takes its normal action array; an ``ActionWrapper`` that rescales actions does
not understand it, and should not sit between a supervisor and the car.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DriveCommand"]


@dataclass(frozen=True)
class DriveCommand:
    """Drive one env step with this steering [rad] and speed [m/s], as given (the supervisor's stop
    is speed 0), instead of an agent's normalised action."""

    steer: float
    speed: float
