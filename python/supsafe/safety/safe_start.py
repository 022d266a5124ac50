"""Where a supervised car may start: the first pose along the centerline, from a given arc length on,
from which the supervisor has a safe action.

A map's start need not be one: a SLAM map's extracted centerline starts at the world origin, which may
lie just before a corner the kernel's speed cannot take from a straight-ahead start. A car started
there is stopped by the supervisor at once, and a constant-speed kernel has no mode to move off with.
Supervised training (:class:`~supsafe.sim.wrappers.SupervisorWrapper`) and supervised test laps
(:func:`~supsafe.rl.evaluation.run_laps`) start at :func:`first_safe_pose` instead.
"""

from __future__ import annotations

import numpy as np

from .. import _core

__all__ = ["START_SEARCH_STEP", "STANDSTILL", "has_safe_action", "first_safe_pose", "stopped_for_good"]

#: Step [m] along the centerline between the poses tried.
START_SEARCH_STEP = 0.05
#: A car slower than this [m/s] stands still.
STANDSTILL = 1e-3


def has_safe_action(supervisor, pose, speed: float, pending_steer: float = 0.0) -> bool:
    """Whether ``supervisor`` has a safe action for the car at ``pose`` (x, y, yaw) driving at ``speed``
    with straight wheels and ``pending_steer`` at the head of its FIFO. Resets the supervisor's FIFO to
    ``pending_steer``."""
    supervisor.reset(pending_steer=float(pending_steer))
    state = np.array([pose[0], pose[1], 0.0, float(speed), pose[2], 0.0, 0.0], dtype=np.float64)
    ok = supervisor.supervise(state, 0.0, float(speed)).status != _core.SupervisorStatus.NO_SAFE_ACTION
    supervisor.reset(pending_steer=float(pending_steer))
    return bool(ok)


def first_safe_pose(supervisor, centerline, s0: float, speed: float, step: float = START_SEARCH_STEP):
    """``(shift, (x, y, yaw))``: the first pose at arc length s0 + k · step (k = 0, 1, ...; one lap at
    most), facing along ``centerline``, with a safe action at ``speed`` (:func:`has_safe_action`); None
    when there is none."""
    length = float(centerline.length)
    for k in range(int(length / step) + 1):
        s = (float(s0) + k * step) % length
        x, y = centerline.point_at(s)
        pose = (float(x), float(y), float(centerline.heading_at(s)))
        if has_safe_action(supervisor, pose, speed):
            return k * step, pose
    return None


def stopped_for_good(status: str, speed_modes: bool, speed: float, standstill: float = STANDSTILL) -> bool:
    """Whether a car is stopped for good: the supervisor found no safe action (``status``, a name of
    :data:`~supsafe.safety.supervised_action.STATUS_NAMES`), the car stands still at ``speed`` (slower
    than ``standstill``: a measured speed on a real car needs more than the simulator's default), and
    the kernel has no speed modes (a constant-speed kernel has no mode to move off with; a speed kernel
    moves off as soon as a slow mode is certified)."""
    return bool(status == "no_safe_action" and not speed_modes and abs(float(speed)) < standstill)
