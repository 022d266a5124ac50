"""A progress term for the supervised reward (:attr:`~supsafe.rl.train_config.TrainConfig.progress_reward`).

The paper's supervised reformulation rewards only -1 at an intervention: an agent that chooses its
speed gets nothing for driving faster (standing still is as good as racing, as long as the supervisor
stays quiet). For the speed study the supervised reward may add the baseline's progress term,
``weight * (p_t - p_{t-1}) / p_total`` along the centerline, to every step without an intervention;
a step with an intervention (or a crash) keeps the paper's -1 alone. Off (weight 0) by default: the
paper's constant-speed method is unchanged.

Two variants (:attr:`~supsafe.rl.train_config.TrainConfig.progress_reward_unit`,
:attr:`~supsafe.rl.train_config.TrainConfig.step_cost`): the progress in metres instead of laps
(``weight * (p_t - p_{t-1})``), so that the term's size does not shrink with the lap length, and a
cost per step without an intervention, so that standing still is no longer free and a lap's total
rises as its time falls.
"""

from __future__ import annotations

import math

import gymnasium as gym

from ..errors import SupsafeError
from ..sim.wrappers import track_length

__all__ = ["PROGRESS_UNITS", "SupervisedProgressReward"]

#: What the progress term counts: ``"lap"`` (a fraction of a lap, the baseline's) or ``"metre"``.
PROGRESS_UNITS = ("lap", "metre")


class SupervisedProgressReward(gym.Wrapper):
    """Wraps a :class:`~supsafe.sim.wrappers.SupervisorWrapper`: its reward (-1 at an intervention,
    else 0) plus ``weight`` × the progress along the centerline (as a fraction of a lap, or with
    ``unit="metre"`` in metres) minus ``step_cost`` on steps without an intervention or a crash. A
    continued reset (the supervised car is not moved) keeps the progress reference; a real one takes
    the car's new progress."""

    def __init__(self, env: gym.Env, weight: float, *, unit: str = "lap", step_cost: float = 0.0) -> None:
        super().__init__(env)
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight >= 0):
            raise SupsafeError(f"SupervisedProgressReward needs a non-negative weight, got {weight!r}")
        if not (isinstance(step_cost, (int, float)) and math.isfinite(step_cost) and step_cost >= 0):
            raise SupsafeError(f"SupervisedProgressReward needs a non-negative step_cost, got {step_cost!r}")
        if not (weight > 0 or step_cost > 0):
            raise SupsafeError("SupervisedProgressReward needs a positive weight or step_cost")
        if unit not in PROGRESS_UNITS:
            raise SupsafeError(f"unknown progress unit {unit!r} (expected one of: {', '.join(PROGRESS_UNITS)})")
        self.weight = float(weight)
        self.unit = unit
        self.step_cost = float(step_cost)
        self.track_length = float(track_length(env))
        if not (self.track_length > 0):
            raise SupsafeError("SupervisedProgressReward needs a track with a centerline of positive length")
        #: progress [m] -> the term's unit
        self._scale = self.weight / self.track_length if unit == "lap" else self.weight
        self._progress = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        if "progress" in info:  # a real reset; a continued one ({"continued": True}) leaves the car where it is
            self._progress = float(info["progress"])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        progress = float(info.get("progress", self._progress))
        penalised = bool(info.get("intervened", False) or info.get("collision", False))
        if not penalised:
            reward = float(reward) + self._scale * (progress - self._progress) - self.step_cost
        self._progress = progress
        return obs, float(reward), terminated, truncated, info

    # checkpoint support (snapshot_env / restore_env)
    def get_wrapper_state(self) -> dict:
        return {"progress": self._progress}

    def set_wrapper_state(self, state: dict) -> None:
        self._progress = float(state["progress"])
