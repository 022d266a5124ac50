"""Gymnasium wrappers for the two training methods of the paper.

* :class:`SupervisorWrapper` — the supervised reformulation. Every action is checked by the C++
  supervisor from the car's true state; an unsafe one is replaced by the supervisor's safe action.
  An intervention is the agent's only signal: reward -1 and ``terminated=True`` (0 otherwise). The
  car is *not* reset: the next ``reset()`` (without seed or options) continues from where it is,
  so the episode boundary exists only for the learner, as on the real car.
* :class:`BaselineReward` — conventional training: progress reward Δp / p_total along the
  centerline, +1 per completed lap, -1 on a crash (terminated; the next ``reset()`` puts the car
  back at the start), optional truncation after ``max_episode_steps``.

Both work with any gymnasium agent and compose with other wrappers: every step and reset goes
through the wrappers between them and the car (a ``TimeLimit`` counts supervised steps), and what
they read from the car they read with ``get_wrapper_attr``. They need, from the wrapped
environment, what :class:`supsafe.sim.env.F1TenthEnv` provides (see the functions at the end of this
module, the only place that knows its interface): the true vehicle state, a step with an explicit
(steer, speed) command as a :class:`~supsafe.sim.drive_command.DriveCommand` (the supervisor's stop
needs speed 0), a reset to a given pose, and a snapshot / restore of its state for checkpoints.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from ..errors import SupsafeError
from ..safety.safe_start import first_safe_pose, has_safe_action, stopped_for_good
from ..safety.supervised_action import supervise_action
from .drive_command import DriveCommand
from .env_options import action_of_speed, speed_of_action

__all__ = [
    "SupervisorWrapper",
    "BaselineReward",
    "true_state",
    "step_command",
    "reset_pose",
    "snapshot_env",
    "restore_env",
]


class SupervisorWrapper(gym.Wrapper):
    """Checks every action with ``supervisor`` (a :class:`supsafe._core.Supervisor`).

    ``step(action)``: ``action`` is the normalised steering in [-1, 1] (x ``max_steer`` rad), and,
    when the environment's action has a speed entry (``max_speed`` or ``speed_action``), the speed
    mapped as the environment maps it (:func:`~supsafe.sim.env_options.speed_of_action`). The
    supervisor sees the environment's true state; the applied command is its decision (the agent's
    own action when safe). Returns reward -1 and ``terminated=True`` when it intervened, else 0;
    a collision (which the supervisor should make impossible) also gives -1, terminates, and makes
    the next ``reset()`` a real one. ``info`` gains ``agent_action``, ``applied_action`` (normalised,
    the action's shape), ``agent_speed`` and ``applied_speed`` [m/s], ``intervened``,
    ``supervisor_status`` (``"safe"``, ``"intervened"``, ``"no_safe_action"``, ``"invalid_input"``),
    ``fallback`` and ``lap_completed``.

    The speed: with a kernel with speed modes (``supervisor.speed_modes``) the agent's speed is checked
    as asked and the decision's speed applied (a speed above the kernel's top is clamped to it and
    reported as an intervention); a steering-only agent asks for the environment's constant speed.
    An action with a speed entry over a constant-speed kernel is refused (SupsafeError): that
    supervisor certifies one speed, and dropping the agent's speed would be silent.

    ``reset()`` after an intervention continues from the current state and returns the latest
    observation (``info["continued"] = True``); ``reset(seed=...)`` or ``reset(options=...)`` always
    resets the car. Counters: ``interventions``, ``no_safe_action``, ``crashes``, ``steps``.

    Two cases where the car would only stand still, so the wrapper starts it elsewhere:

    * a start outside the kernel. A reset that puts the car on the centerline (no ``pose`` or
      ``state`` option: the track's start, or a random start) moves it forward along the centerline to
      the first pose from which the supervisor has a safe action
      (:func:`~supsafe.safety.safe_start.first_safe_pose`), and says how far in ``info["start_shift"]``
      [m]. A track with no such pose raises SupsafeError.
    * a stop for good: no safe action, the car at a standstill, and a constant-speed kernel (it has no
      mode to move off with). The step is an intervention as any other (``info["stopped"] = True``) and
      the next ``reset()`` puts the car back at the start. A speed kernel moves off by itself.
    """

    def __init__(self, env: gym.Env, supervisor) -> None:
        super().__init__(env)
        if supervisor is None:
            raise SupsafeError("SupervisorWrapper needs a supervisor")
        shape = getattr(env.action_space, "shape", None)
        shape = (1,) if shape is None else tuple(shape)
        if shape not in ((1,), (2,)):
            raise SupsafeError(f"SupervisorWrapper: the environment's action has shape {shape}; expected (1,) "
                               "(steer) or (2,) (steer, speed)")
        self._speed_modes = bool(getattr(supervisor, "speed_modes", False))
        self._chooses_speed = shape == (2,)
        if self._chooses_speed and not self._speed_modes:
            # Refuse rather than drop the speed: the supervisor certifies one constant speed.
            raise SupsafeError(
                f"SupervisorWrapper: the environment's action has shape {shape} (steer, speed), but the kernel "
                f"certifies one constant speed ({float(supervisor.speed):g} m/s); use a kernel with speed modes "
                "(kernel_params('robust', speeds=N, speed=TOP), `supsafe kernel build --max-speed`) or a "
                "steering-only action"
            )
        self.supervisor = supervisor
        self._max_steer = float(env.get_wrapper_attr("max_steer"))
        self._speed_range = tuple(env.get_wrapper_attr("speed_range")) if self._chooses_speed else None
        # What a steering-only agent asks for from a speed kernel, and where a reset starts the car: the
        # environment's constant speed (within the kernel's top); the kernel's speed for a constant-speed one.
        top = float(supervisor.speed)
        self._constant_speed = min(float(env.get_wrapper_attr("speed")), top) if self._speed_modes else top
        self._continue = False
        self._last_obs: np.ndarray | None = None
        self._last_laps = 0
        self.interventions = 0
        self.no_safe_action = 0
        self.crashes = 0
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._continue and self._last_obs is not None and seed is None and not options:
            self._continue = False
            return self._last_obs.copy(), {"continued": True}
        obs, info = self.env.reset(seed=seed, options=_at_speed(options, self._constant_speed))
        if not (options and ("pose" in options or "state" in options)):
            obs, info = self._safe_start(obs, info, options)
        self.supervisor.reset(pending_steer=pending_steer(self.env))
        self._continue = False
        self._last_obs = np.array(obs, copy=True)
        self._last_laps = int(info.get("laps", 0))
        return obs, info

    def _safe_start(self, obs, info, options: dict | None):
        """The reset's start, or the first pose forward along the centerline with a safe action."""
        state = true_state(self.env)
        pose, speed = (float(state[0]), float(state[1]), float(state[4])), float(state[3])
        info["start_shift"] = 0.0
        if has_safe_action(self.supervisor, pose, speed, pending_steer(self.env)):
            return obs, info
        track_map = self.env.get_wrapper_attr("track_map")
        cl = track_map.centerline
        found = first_safe_pose(self.supervisor, cl, float(cl.project(pose[0], pose[1])[0]), speed)
        if found is None:
            raise SupsafeError(
                f"SupervisorWrapper: no pose along the centerline of map '{track_map.name}' at {speed:g} m/s "
                "from which the supervisor has a safe action: the kernel does not cover the track "
                "(supsafe map check MAP --coverage)")
        moved = {k: v for k, v in (options or {}).items() if k != "random"}
        obs, info = self.env.reset(options={**moved, "pose": found[1], "speed": speed})
        info["start_shift"] = found[0]
        return obs, info

    def step(self, action):
        # float32: the action space's type, whatever the agent hands in
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        # A steering-only agent over a constant-speed kernel asks for no speed (the kernel's is not a change).
        asked = (speed_of_action(a[1], self._speed_range) if self._chooses_speed
                 else self._constant_speed if self._speed_modes else None)
        act = supervise_action(self.supervisor, true_state(self.env), a, max_steer=self._max_steer, speed=asked)
        obs, _, terminated, truncated, info = step_command(self.env, act.steer, act.speed)
        # The environment terminates only on a collision (sticky within a step: a crash in any
        # physics step of the period counts even if the last one is clear).
        collision = bool(info.get("collision", False) or terminated)
        info["collision"] = collision
        self.steps += 1
        self.interventions += act.intervened
        self.no_safe_action += act.status == "no_safe_action"
        self.crashes += collision
        reward = -1.0 if (act.intervened or collision) else 0.0
        laps = int(info.get("laps", 0))
        if self._chooses_speed:
            agent_speed = float(np.clip(a[1], -1.0, 1.0)) if np.isfinite(a[1]) else math.nan
            info["agent_action"] = np.array([act.agent_steer, agent_speed], dtype=np.float32)
            info["applied_action"] = np.array([act.steer / self._max_steer,
                                               action_of_speed(act.speed, self._speed_range)], dtype=np.float32)
        else:
            info["agent_action"] = np.array([act.agent_steer], dtype=np.float32)
            info["applied_action"] = np.array([act.steer / self._max_steer], dtype=np.float32)
        info["agent_speed"] = act.agent_speed
        info["applied_speed"] = act.speed
        info["intervened"] = act.intervened
        info["supervisor_status"] = act.status
        info["fallback"] = act.fallback
        info["supervisor_mode"] = int(act.decision.mode)  # the kernel mode of a nearest_mode fallback, else -1
        info["lap_completed"] = laps > self._last_laps
        self._last_laps = laps
        self._last_obs = np.array(obs, copy=True)
        if terminated or truncated or collision:
            # The environment ended the car's episode (a crash, a time limit): reset it for real.
            self._continue = False
            terminated = bool(terminated or collision)
        elif act.intervened:
            # Stopped for good: a real reset, not a continue.
            stopped = stopped_for_good(act.status, self._speed_modes, true_state(self.env)[3])
            info["stopped"] = stopped
            self._continue = not stopped
            terminated = True
        return obs, reward, terminated, truncated, info

    # checkpoint support
    def get_wrapper_state(self) -> dict:
        return {
            "continue": self._continue,
            "last_obs": None if self._last_obs is None else self._last_obs.tolist(),
            "last_laps": self._last_laps,
            "pending_steer": float(self.supervisor.pending_steer),
            "counters": [self.interventions, self.no_safe_action, self.crashes, self.steps],
        }

    def set_wrapper_state(self, state: dict) -> None:
        self._continue = bool(state["continue"])
        self._last_obs = None if state["last_obs"] is None else np.asarray(state["last_obs"], dtype=np.float32)
        self._last_laps = int(state["last_laps"])
        self.supervisor.pending_steer = float(state["pending_steer"])
        self.interventions, self.no_safe_action, self.crashes, self.steps = (int(v) for v in state["counters"])


class BaselineReward(gym.Wrapper):
    """The conventional reward: ``(p_t - p_{t-1}) / p_total`` along the centerline, ``+lap_reward``
    when a lap is completed, and ``crash_reward`` (replacing the rest) with ``terminated=True`` on a
    collision. ``max_episode_steps`` truncates long episodes (they bootstrap). ``info`` gains
    ``agent_action``, ``applied_action`` (the same), ``intervened=False`` and ``lap_completed``."""

    def __init__(self, env: gym.Env, max_episode_steps: int | None = None, crash_reward: float = -1.0,
                 lap_reward: float = 1.0) -> None:
        super().__init__(env)
        self.track_length = float(track_length(env))
        if not (self.track_length > 0):
            raise SupsafeError("BaselineReward needs a track with a centerline of positive length")
        if max_episode_steps is not None and max_episode_steps <= 0:
            raise SupsafeError(f"max_episode_steps must be positive, got {max_episode_steps}")
        self.max_episode_steps = max_episode_steps
        self._speed = float(env.get_wrapper_attr("speed"))
        self._speed_range = (tuple(env.get_wrapper_attr("speed_range"))
                             if tuple(getattr(env.action_space, "shape", (1,))) == (2,) else None)
        self.crash_reward = float(crash_reward)
        self.lap_reward = float(lap_reward)
        self._progress = 0.0
        self._laps = 0
        self._elapsed = 0
        self.crashes = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=_at_speed(options, self._speed))
        self._progress = float(info.get("progress", 0.0))
        self._laps = int(info.get("laps", 0))
        self._elapsed = 0
        return obs, info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        progress, laps = float(info.get("progress", self._progress)), int(info.get("laps", self._laps))
        collision = bool(info.get("collision", False) or terminated)  # the env terminates on collisions
        info["collision"] = collision
        reward = (progress - self._progress) / self.track_length
        lap_completed = laps > self._laps
        if lap_completed:
            reward += self.lap_reward * (laps - self._laps)
        if collision:
            reward = self.crash_reward
            terminated = True
            self.crashes += 1
        self._progress, self._laps = progress, laps
        self._elapsed += 1
        if self.max_episode_steps is not None and self._elapsed >= self.max_episode_steps and not terminated:
            truncated = True
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        info["agent_action"] = a
        info["applied_action"] = a
        chosen = self._speed_range is not None and a.size > 1
        info["applied_speed"] = speed_of_action(a[1], self._speed_range) if chosen else self._speed
        info["intervened"] = False
        info["lap_completed"] = lap_completed
        return obs, float(reward), bool(terminated), bool(truncated), info

    def get_wrapper_state(self) -> dict:
        return {"progress": self._progress, "laps": self._laps, "elapsed": self._elapsed, "crashes": self.crashes}

    def set_wrapper_state(self, state: dict) -> None:
        self._progress = float(state["progress"])
        self._laps = int(state["laps"])
        self._elapsed = int(state["elapsed"])
        self.crashes = int(state["crashes"])


# ---------------------------------------------------------------------------------------------
# What the wrappers, the training loop and the evaluation need from supsafe's environment.


def true_state(env) -> np.ndarray:
    """The car's 7-D state [x, y, steer, speed, yaw, yaw_rate, slip] (float64)."""
    return np.asarray(env.get_wrapper_attr("vehicle_state")(), dtype=np.float64)


def pending_steer(env) -> float:
    """The steering command at the head of the actuator FIFO (what the supervisor must assume)."""
    try:
        getter = env.get_wrapper_attr("pending_steer")
    except AttributeError:
        return 0.0
    value = getter() if callable(getter) else getter
    value = np.asarray(value, dtype=np.float64).reshape(-1)
    return float(value[-1]) if value.size else 0.0


def step_command(env, steer: float, speed: float):
    """One planner period with an explicit (steering [rad], speed [m/s]) command, through every
    wrapper of ``env`` (a :class:`~supsafe.sim.drive_command.DriveCommand` as the action)."""
    return env.step(DriveCommand(float(steer), float(speed)))


def reset_pose(env, pose, speed: float | None = None):
    """Reset the car at ``pose`` (x, y, yaw) with ``speed``, through every wrapper of ``env`` (a
    time limit restarts its count); returns ``(obs, info)``."""
    options: dict[str, Any] = {"pose": tuple(float(v) for v in pose)}
    if speed is not None:
        options["speed"] = float(speed)
    return env.reset(options=options)


def _at_speed(options: dict | None, speed: float) -> dict:
    """Reset options that start the car at the driving speed (the paper's constant-speed setup;
    the kernel certifies exactly that speed), unless they give a speed or a full state."""
    options = dict(options or {})
    if "speed" not in options and "state" not in options:
        options["speed"] = speed
    return options


def track_length(env) -> float:
    """Length of the track's centerline [m]."""
    return float(env.get_wrapper_attr("track_map").centerline.length)


def _chain(env):
    """The wrappers from the outermost in, then the base environment."""
    out = []
    e = env
    while isinstance(e, gym.Wrapper):
        out.append(e)
        e = e.env
    out.append(e)
    return out


def snapshot_env(env) -> dict:
    """Everything needed to continue exactly where the environment (and supsafe's wrappers) are."""
    chain = _chain(env)
    base = chain[-1]
    if not hasattr(base, "get_state"):
        raise SupsafeError(f"{type(base).__name__} cannot be checkpointed (no get_state)")
    return _plain({
        "base": base.get_state(),
        "wrappers": [w.get_wrapper_state() if hasattr(w, "get_wrapper_state") else None for w in chain[:-1]],
    })


def _plain(value):
    """Numpy scalars and arrays as Python numbers and lists, so that a checkpoint stores plain values
    (it is read back with torch's weights-only loader, which executes nothing)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def restore_env(env, snap: dict) -> None:
    """Undo :func:`snapshot_env`'s difference: the environment continues from the snapshot."""
    chain = _chain(env)
    states = snap["wrappers"]
    if len(states) != len(chain) - 1:
        raise SupsafeError("the checkpoint's environment has other wrappers than this one")
    chain[-1].set_state(snap["base"])
    for w, s in zip(chain[:-1], states):
        if s is not None:
            w.set_wrapper_state(s)

