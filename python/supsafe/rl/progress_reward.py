"""A progress term for the supervised reward (:attr:`~supsafe.rl.train_config.TrainConfig.progress_reward`).

The paper's supervised reformulation rewards only -1 at an intervention: an agent that chooses its
speed gets nothing for driving faster (standing still is as good as racing, as long as the supervisor
stays quiet). For the speed study the supervised reward may add the baseline's progress term,
``weight * (p_t - p_{t-1}) / p_total`` along the centerline, to every step without an intervention;
a step with an intervention (or a crash) keeps the paper's -1 alone. Off (weight 0) by default: the
paper's constant-speed method is unchanged.
"""

from __future__ import annotations

import math

import gymnasium as gym

from ..errors import SupsafeError
from ..sim.wrappers import track_length

__all__ = ["SupervisedProgressReward"]


class SupervisedProgressReward(gym.Wrapper):
    """Wraps a :class:`~supsafe.sim.wrappers.SupervisorWrapper`: its reward (-1 at an intervention,
    else 0) plus ``weight`` × the progress along the centerline as a fraction of a lap on steps
    without an intervention or a crash. A continued reset (the supervised car is not moved) keeps
    the progress reference; a real one takes the car's new progress."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight > 0):
            raise SupsafeError(f"SupervisedProgressReward needs a positive weight, got {weight!r}")
        self.weight = float(weight)
        self.track_length = float(track_length(env))
        if not (self.track_length > 0):
            raise SupsafeError("SupervisedProgressReward needs a track with a centerline of positive length")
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
            reward = float(reward) + self.weight * (progress - self._progress) / self.track_length
        self._progress = progress
        return obs, float(reward), terminated, truncated, info

    # checkpoint support (snapshot_env / restore_env)
    def get_wrapper_state(self) -> dict:
        return {"progress": self._progress}

    def set_wrapper_state(self, state: dict) -> None:
        self._progress = float(state["progress"])
