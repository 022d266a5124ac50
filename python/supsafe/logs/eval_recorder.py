"""Test laps as a ROS 2 bag (``supsafe evaluate --log-format mcap``): the bag directory
``eval<suffix>_bag/`` beside the run's ``eval<suffix>.json``, with the topics of
:mod:`supsafe.logs.sim_recorder`. The laps' steps are numbered on over all laps and stamped on one
clock (lap after lap), the decision's ``episode`` is the lap's index, and each lap begins with a
``lap_start`` event (its start arc length in ``detail``)."""

from __future__ import annotations

import math

from .sim_recorder import SimBagRecorder, StepInputs

__all__ = ["EvalBag"]


class EvalBag:
    """What :func:`~supsafe.rl.evaluation.run_laps` hands a recording of its laps."""

    def __init__(self, directory, file_name: str) -> None:
        self.recorder = SimBagRecorder(directory, file_name)
        self.step = 0
        self.lap = -1
        self._inputs: StepInputs | None = None
        self._period = 0.1

    def begin_lap(self, start_s: float) -> None:
        self.lap += 1
        self.recorder.write_event(self.step * self._period, self.step, self.lap, "lap_start", detail=f"{start_s:.6f}")

    def before_step(self, env, obs, supervisor) -> None:
        self._period = float(env.unwrapped.period)
        self._inputs = self.recorder.capture(env, obs, supervisor)

    def after_step(self, *, agent_steer: float, agent_speed: float, steer: float, speed: float, supervised,
                   info: dict, crashed: bool, lap_completed: bool) -> None:
        """One driven step: the agent's and the applied command, the
        :class:`~supsafe.safety.supervised_action.SupervisedAction` (None without a supervisor)."""
        assert self._inputs is not None
        pose = info.get("pose", (math.nan,) * 3)
        decision = {
            "episode": self.lap,
            "source": "supervisor" if supervised is not None and supervised.intervened else "agent",
            "status": supervised.status if supervised is not None else "",
            "fallback": supervised.fallback if supervised is not None else "",
            "mode": int(supervised.decision.mode) if supervised is not None else -1,
            "intervened": bool(supervised is not None and supervised.intervened),
            "agent_steer": float(agent_steer), "agent_speed": float(agent_speed),
            "applied_steer": float(steer), "applied_speed": float(speed),
            "reward": 0.0, "terminated": bool(crashed), "truncated": False, "collision": bool(crashed),
            "x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[2]),
            "speed": float(info.get("speed", math.nan)),
            "laps": int(info.get("laps", 0)), "progress": float(info.get("progress", math.nan)),
        }
        t = self.step * self._period
        self.recorder.write_step(t, self.step, self._inputs, decision)
        self.recorder.step_events(t, self.step, decision, lap_completed=lap_completed)
        self.step += 1
        self._inputs = None

    def close(self) -> None:
        self.recorder.close()
