"""The per-step log of a training run as a ROS 2 bag (``--log-format mcap``): ``log.mcap`` and
``metadata.yaml`` in the run directory, which is then a rosbag2 bag directory (``ros2 bag info
DIR``). Every column of the CSV log is a field of the step's ``/supsafe/decision`` message, so
:func:`read_bag_log` gives the same columns back; the bag adds the scan, pose and command of each
step and the run's events (:mod:`supsafe.logs.sim_recorder`).

A resumed run keeps the bag's steps before its checkpoint and continues after them, as the CSV log
is cut back to the checkpoint's length.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import SupsafeError
from .bag_reader import read_decisions
from .sim_recorder import SimBagRecorder, StepInputs

__all__ = ["McapStepLog", "read_bag_log"]


class McapStepLog:
    """The training loop's log in a bag. ``columns``: the CSV log's columns (the order of the rows
    :meth:`add_step` takes). ``resume_below``: continue the bag at ``path`` after that many steps."""

    fmt = "mcap"

    def __init__(self, path, columns: tuple, resume_below: int | None = None) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self._recorder = SimBagRecorder(self.path.parent, self.path.name, resume_below=resume_below)
        self._inputs: StepInputs | None = None
        self._agent = (math.nan, math.nan)
        self._period = 0.1

    def before_step(self, env, obs, action) -> None:
        """What the step's check starts from (called before ``env.step``)."""
        self._inputs = self._recorder.capture(env, obs)
        self._agent = self._recorder.agent_command(env, action)
        self._period = float(env.unwrapped.period)

    def add_step(self, values: tuple, info: dict) -> None:
        """The step's log row (``columns``) and the environment's ``info``."""
        if self._inputs is None:
            raise SupsafeError("McapStepLog.add_step without before_step")
        row = dict(zip(self.columns, values))
        step = int(row["step"])
        t = step * self._period
        decision = {
            "episode": int(row["episode"]),
            "source": "supervisor" if row["intervened"] else "agent",
            "status": str(row["status"]),
            "fallback": str(info.get("fallback", "")),
            "mode": int(info.get("supervisor_mode", -1)),
            "intervened": bool(row["intervened"]),
            "agent_steer": float(self._agent[0]), "agent_speed": float(self._agent[1]),
            "applied_steer": float(row["applied_steer"]), "applied_speed": float(row["applied_speed"]),
            "reward": float(row["reward"]), "terminated": bool(row["terminated"]),
            "truncated": bool(row["truncated"]), "collision": bool(row["collision"]),
            "x": float(row["x"]), "y": float(row["y"]), "yaw": float(row["yaw"]), "speed": float(row["speed"]),
            "laps": int(row["laps"]), "progress": float(row["progress"]),
        }
        self._recorder.write_step(t, step, self._inputs, decision)
        self._recorder.step_events(t, step, decision, lap_completed=bool(info.get("lap_completed", False)))
        self._inputs = None

    def add_updates(self, step: int, episode: int, count: int, stats: dict | None) -> None:
        """``count`` TD3 updates ran after ``step`` (their last losses in ``stats``)."""
        stats = stats or {}
        self._recorder.write_event(step * self._period, step, episode, "update", count=count,
                                   critic_loss=float(stats.get("critic_loss", math.nan)),
                                   actor_loss=float(stats.get("actor_loss", math.nan)))

    def flush(self) -> int:
        return self._recorder.flush()

    def close(self) -> None:
        self._recorder.close()


def read_bag_log(path, columns: tuple) -> dict:
    """The per-step log ``columns`` of a supsafe bag (a bag directory or its ``.mcap``), as numpy
    arrays: ``status`` as strings, whole-number columns as int64, the rest float64."""
    decisions = read_decisions(path)
    out = {}
    for c in columns:
        values = [d[c] for d in decisions]
        if c == "status":
            out[c] = np.array(values, dtype=str)
        elif values and isinstance(values[0], (bool, int, np.integer, np.bool_)):
            out[c] = np.array(values, dtype=np.int64)
        else:
            out[c] = np.array(values, dtype=np.float64)
    return out
