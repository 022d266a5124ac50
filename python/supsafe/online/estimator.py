"""The supervisor's state at a tick's time, rebuilt from late, noisy pose measurements and the
commands the loop sent."""

from __future__ import annotations

import collections
import math

import numpy as np

from .. import _core
from ..errors import SupsafeError

__all__ = ["StateEstimator"]

#: Above this speed [m/s] the car moves a measurable distance between two poses (2.5 mm at 40 Hz).
_MOVING_SPEED = 0.1
#: A pose received again within this time [s] of the same pose is a repeat, not a measurement.
_REPEAT_WINDOW_S = 1.0


class StateEstimator:
    """The supervisor's 7-D state [x, y, δ, v, ψ, r, β] at a tick's time from the latest pose.

    A pose measurement brings (x, y, ψ) at its stamp, optionally the speed, yaw rate and slip (an
    odometry twist); the steering angle is not measured on an F1Tenth car, so it is the actuator
    model's response to the commands this loop sent (FIFO delay, rate limit ``sv_max``). A missing
    speed is estimated from consecutive poses. With ``predict`` the state is rolled forward from the
    stamp to the tick's time through the vehicle model under the commands in effect meanwhile —
    a particle filter's pose is tens of milliseconds old.
    """

    def __init__(self, params=None, *, dt: float = 0.01, steer_delay_steps: int = 2, predict: bool = True,
                 history_s: float = 2.0) -> None:
        self.params = params if params is not None else _core.VehicleParams()
        self.dt = float(dt)
        self.delay = int(steer_delay_steps) * self.dt
        self.predict = bool(predict)
        self.history_s = float(history_s)
        self._vehicle = _core.Vehicle(self.params, _core.Integrator.RK4, self.dt, int(steer_delay_steps))
        self._steer_delay_steps = int(steer_delay_steps)
        # (time, steer command, speed command), oldest first; the first entry's steer is taken as
        # the steering angle at its time (the integration's initial condition).
        self._commands: collections.deque = collections.deque()
        self._meas: np.ndarray | None = None  # state at the stamp
        self._stamp = -math.inf
        self._prev_pose: tuple | None = None   # (stamp, x, y) for speed from pose differences
        self._speed_estimate = 0.0
        self._seen: tuple | None = None  # (stamp, x, y, yaw) of the previous pose received, accepted or not

    # ---- inputs ----------------------------------------------------------------------------
    def observe(self, x: float, y: float, yaw: float, stamp: float, speed: float | None = None,
                yaw_rate: float | None = None, slip: float | None = None,
                steer: float | None = None) -> None:
        """A pose measurement taken at ``stamp``. Non-finite values raise and change nothing."""
        vals = [x, y, yaw, stamp] + [v for v in (speed, yaw_rate, slip, steer) if v is not None]
        if not all(math.isfinite(float(v)) for v in vals):
            raise SupsafeError(f"pose measurement must be finite, got x={x}, y={y}, yaw={yaw}, stamp={stamp}, "
                               f"speed={speed}, yaw_rate={yaw_rate}, slip={slip}, steer={steer}")
        stamp = float(stamp)
        if speed is None:
            if self._prev_pose is not None and stamp - self._prev_pose[0] > 1e-3:
                ps, px, py = self._prev_pose
                self._speed_estimate = math.hypot(x - px, y - py) / (stamp - ps)
            speed = self._speed_estimate
        self._prev_pose = (stamp, float(x), float(y))
        s = np.array([x, y, 0.0, speed, yaw, yaw_rate or 0.0, slip or 0.0], dtype=np.float64)
        s[2] = self.steer_at(stamp) if steer is None else float(steer)
        self._meas = s
        self._stamp = stamp

    def repeats_while_moving(self, x: float, y: float, yaw: float, stamp: float) -> bool:
        """Whether (x, y, yaw) equals the previous pose received exactly, stamped later (within
        ``_REPEAT_WINDOW_S``), while the latest measurement had the car moving: a localisation that
        froze and restamps its last pose. Remembers this pose as the previous one received."""
        seen, self._seen = self._seen, (float(stamp), float(x), float(y), float(yaw))
        m = self._meas
        return (seen is not None and m is not None and abs(m[3]) > _MOVING_SPEED
                and 0.0 < self._seen[0] - seen[0] <= _REPEAT_WINDOW_S and seen[1:] == self._seen[1:])

    def command(self, t: float, steer: float, speed: float) -> None:
        """Record the command sent at time ``t`` (it holds until the next one)."""
        if self._commands and t < self._commands[-1][0]:
            t = self._commands[-1][0]  # a clock step backward: keep the log ordered
        self._commands.append((float(t), float(steer), float(speed)))
        # Keep history_s of commands, and always the one in effect before that.
        while len(self._commands) > 2 and self._commands[1][0] < t - self.history_s:
            self._commands.popleft()

    def reset(self) -> None:
        self._commands.clear()
        self._meas = None
        self._stamp = -math.inf
        self._prev_pose = None
        self._speed_estimate = 0.0
        self._seen = None

    # ---- outputs ---------------------------------------------------------------------------
    @property
    def stamp(self) -> float:
        """Stamp of the latest measurement (-inf before the first)."""
        return self._stamp

    @property
    def has_measurement(self) -> bool:
        return self._meas is not None

    def steer_command_at(self, t: float) -> float:
        """The steering command in effect at time ``t`` (0 before the first)."""
        cmd = 0.0
        for tc, steer, _ in self._commands:
            if tc > t:
                break
            cmd = steer
        return cmd

    def _speed_command_at(self, t: float, default: float) -> float:
        cmd = default
        for tc, _, speed in self._commands:
            if tc > t:
                break
            cmd = speed
        return cmd

    def steer_at(self, t: float) -> float:
        """The steering angle at time ``t``: each command reaches the actuator ``delay`` after it was
        sent, and the angle moves toward it at ``sv_max``."""
        if not self._commands:
            return 0.0
        cmds = self._commands
        delta = cmds[0][1]
        rate = float(self.params.sv_max)
        for k in range(1, len(cmds)):
            t_k = cmds[k][0] + self.delay  # command k starts acting
            if t_k >= t:
                break
            t_next = cmds[k + 1][0] + self.delay if k + 1 < len(cmds) else math.inf
            span = min(t, t_next) - t_k
            target = cmds[k][1]
            step = rate * span
            delta = target if abs(target - delta) <= step else delta + math.copysign(step, target - delta)
        lo, hi = float(self.params.s_min), float(self.params.s_max)
        return min(max(delta, lo), hi)

    def state_at(self, now: float) -> np.ndarray:
        """The estimated state at ``now`` (a copy). Raises when nothing was measured yet."""
        if self._meas is None:
            raise SupsafeError("StateEstimator: no pose measured yet")
        s = self._meas.copy()
        n = int(round((now - self._stamp) / self.dt))
        if not self.predict or n <= 0:
            return s
        n = min(n, 100)  # a watchdog stops the car long before 1 s; never roll out further
        # FIFO after the physics step ending at the stamp: the commands of the last d steps, oldest
        # first (step j, starting at j·dt, pushes the command in effect at j·dt).
        d = self._steer_delay_steps
        pending = np.array([self.steer_command_at(self._stamp - (d - i) * self.dt + 1e-9) for i in range(d)]) \
            if d > 0 else 0.0
        self._vehicle.reset(s, pending)
        actions = np.empty((n, 2))
        for k in range(n):
            tk = self._stamp + k * self.dt + 1e-9  # a command sent at tk acts from the step starting at tk
            actions[k, 0] = self.steer_command_at(tk)
            actions[k, 1] = self._speed_command_at(tk, s[3])
        out = self._vehicle.rollout(actions)[-1]
        return out if np.isfinite(out).all() else s
