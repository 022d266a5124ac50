"""Test laps: a deterministic policy drives laps with the supervisor removed (or, as an option, on),
and the paper's metrics are computed from the driven paths.

A test lap starts on the centerline at rest heading along it (lap k of N at arc length k·L/N, so
the laps cover the whole track even though the policy and the simulator are deterministic), at the
environment's driving speed, with an empty steering FIFO; it ends when one lap is completed
(success), on a collision (crash) or at the time limit (failure). With the supervisor on, a start from
which it has no safe action moves forward along the centerline to the first one that has
(:func:`supsafe.safety.safe_start.first_safe_pose`), and a car it has stopped for good (a
constant-speed kernel cannot move off) ends its lap at once, as a failure.

Metrics (:func:`summarise`): ``success_rate`` = completed / attempted; over the completed laps
(all laps when none completed) the means of ``lap_time_s``, ``distance_m`` (Σ‖Δp‖) and
``total_curvature`` (Σ|κ| of the path, 1/m); ``mean_abs_steering`` over every step driven;
``normalised_lap_time`` = lap time / the paper's mean lap time for aut/esp/gbr/mco (else None);
``crashes``; ``interventions_per_lap`` (supervisor on); ``mean_speed_m_s`` (the mean of the car's measured
speed over every step of those laps) and ``max_speed_m_s`` (the highest measured speed of any lap).

An agent that chooses its speed (an environment with ``max_speed``) drives at the speed of its action's
second entry (:func:`supsafe.sim.env_options.speed_of_action`); with the supervisor on, that speed is
checked by a kernel with speed modes (a constant-speed supervisor is refused, as the wrapper refuses it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import SupsafeError
from ..logs.eval_recorder import EvalBag
from ..safety.safe_start import first_safe_pose, stopped_for_good
from ..safety.supervised_action import normalised_steer, supervise_action
from ..safety.supervisor import make_supervisor
from ..sim.env import F1TenthEnv
from ..sim.env_options import speed_of_action, speed_options
from ..sim.wrappers import reset_pose, step_command, true_state
from ..track.maps import load_map, missing_centerline_hint
from ..validation import positive_int
from . import metrics as M
from .checkpoint import load_checkpoint
from .run_dir import AGENT_FILE, CHECKPOINT_FILE, LAST_AGENT_FILE, load_run_config
from .train_config import TrainConfig

__all__ = ["EvalConfig", "LapResult", "Validator", "run_laps", "summarise", "evaluate_agent", "evaluate_run",
           "start_poses"]


@dataclass
class EvalConfig:
    """How test laps are run."""

    laps: int = 20
    """Test laps to drive."""
    with_supervisor: bool = False
    """Keep the supervisor on (the paper removes it for testing)."""
    time_limit_s: float | None = None
    """Time limit of one lap [s]; None: 3x the centerline length at the driving speed."""
    spread_starts: bool = True
    """Start lap k at arc length k·L/laps (True) or every lap at the map's start pose (False)."""
    start_s: tuple | None = None
    """Arc lengths [m] of the lap starts, one lap each (overrides ``laps`` and ``spread_starts``):
    the validation laps of a training run start at places the test laps do not."""
    lap_fraction: float = 1.0
    """Fraction of the centerline a lap must cover to count as completed (1: a full lap; the
    validation laps of agent selection drive shorter ones from more starts)."""

    def validate(self) -> EvalConfig:
        if self.start_s is not None:
            s = np.asarray(self.start_s, dtype=np.float64).reshape(-1) if len(self.start_s) else np.zeros(0)
            if s.size == 0 or not np.isfinite(s).all():
                raise SupsafeError(f"start_s must be a non-empty sequence of finite arc lengths, got {self.start_s!r}")
            self.start_s = tuple(float(v) for v in s)
            self.laps = len(self.start_s)
        positive_int("laps", self.laps)
        if not (isinstance(self.lap_fraction, (int, float)) and 0.0 < self.lap_fraction <= 1.0):
            raise SupsafeError(f"lap_fraction must be in (0, 1], got {self.lap_fraction!r}")
        if self.time_limit_s is not None and not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise SupsafeError(f"time_limit_s must be a positive number, got {self.time_limit_s!r}")
        return self


@dataclass
class LapResult:
    """One test lap."""

    start_s: float  #: arc length of the start pose [m]
    completed: bool
    crashed: bool
    timed_out: bool
    time_s: float  #: lap time when completed, else time driven [s]
    path: np.ndarray  #: [N, 2] positions, start included [m]
    steering: np.ndarray  #: applied steering of each step [rad]
    agent_steering: np.ndarray  #: the policy's steering of each step [rad]
    interventions: int = 0
    no_safe_action: int = 0
    first_intervention: int = -1  #: step index of the first intervention (-1: none)
    alone_m: float = math.nan  #: centerline progress before the first intervention or the end [m]
    speeds: np.ndarray = field(default_factory=lambda: np.zeros(0))  #: the car's measured speed after each step [m/s]

    @property
    def distance(self) -> float:
        return M.path_distance(self.path)

    @property
    def total_curvature(self) -> float:
        return M.total_curvature(self.path)

    @property
    def mean_speed(self) -> float:
        """Mean measured speed over the lap's steps [m/s] (NaN for a lap without steps)."""
        return M.mean_speed(self.speeds)

    @property
    def max_speed(self) -> float:
        """Highest measured speed of the lap [m/s] (NaN for a lap without steps)."""
        return M.max_speed(self.speeds)


def start_poses(track_map, n: int, spread: bool = True, start_s=None) -> list[tuple[float, float, float, float]]:
    """(s, x, y, yaw) of the ``n`` lap starts (or of the arc lengths ``start_s``, taken modulo the
    centerline's length)."""
    cl = track_map.centerline
    if cl is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: test laps need one; "
                           + missing_centerline_hint(track_map.yaml_path))
    if start_s is None:
        start_s = [(k * cl.length / n) if spread else 0.0 for k in range(n)]
    out = []
    for s in start_s:
        s = float(s) % cl.length
        x, y = cl.point_at(s)
        out.append((float(s), float(x), float(y), float(cl.heading_at(s))))
    return out


def run_laps(
    policy: Callable[[np.ndarray], np.ndarray],
    env,
    track_map,
    config: EvalConfig | None = None,
    supervisor=None,
    recorder=None,
) -> list[LapResult]:
    """Drive ``config.laps`` test laps with ``policy(obs) -> normalised action`` on ``env`` (an
    unwrapped :class:`~supsafe.sim.env.F1TenthEnv`). With ``supervisor`` each action is checked first;
    ``recorder`` (a :class:`~supsafe.logs.eval_recorder.EvalBag`) records every step."""
    config = (config or EvalConfig()).validate()
    base = env.unwrapped
    max_steer, speed, period = float(base.max_steer), float(base.speed), float(base.period)
    chooses_speed = bool(getattr(base, "speed_action", False))
    speed_range = tuple(base.speed_range) if chooses_speed else None
    speed_modes = supervisor is not None and bool(getattr(supervisor, "speed_modes", False))
    if chooses_speed and supervisor is not None and not speed_modes:
        raise SupsafeError(f"the agent chooses its speed, but the supervisor's kernel certifies one constant speed "
                           f"({float(supervisor.speed):g} m/s): use a kernel with speed modes")
    length = float(track_map.centerline.length)
    limit_s = config.time_limit_s or 3.0 * config.lap_fraction * length / max(speed, 1e-6)
    max_steps = int(math.ceil(limit_s / period))
    partial = config.lap_fraction < 1.0
    goal_m = config.lap_fraction * length
    results = []
    for s0, x, y, yaw in start_poses(track_map, config.laps, config.spread_starts, config.start_s):
        if supervisor is not None:  # a supervised lap starts where the supervisor can drive
            found = first_safe_pose(supervisor, track_map.centerline, s0, speed)  # (0, this pose) when it can
            if found is not None:
                s0, (x, y, yaw) = (s0 + found[0]) % track_map.centerline.length, found[1]
        obs, info = reset_pose(env, (x, y, yaw), speed)
        if supervisor is not None:
            supervisor.reset(0.0)
        if recorder is not None:
            recorder.begin_lap(s0)
        path = [(x, y)]
        steer_log, agent_log, speed_log = [], [], []
        interventions = no_safe = 0
        first = -1
        completed = crashed = False
        time_s = 0.0
        progress = alone = 0.0
        for k in range(max_steps):
            action = policy(obs)
            if recorder is not None:
                recorder.before_step(env, obs, supervisor)
            sa = None
            asked = speed_of_action(np.asarray(action).reshape(-1)[1], speed_range) if speed_range else None
            if supervisor is not None:
                if asked is None and speed_modes:
                    asked = speed  # a steering-only agent over a speed kernel asks for the constant speed
                sa = supervise_action(supervisor, true_state(env), action, max_steer=max_steer, speed=asked)
                if sa.intervened and first < 0:
                    first, alone = k, progress
                interventions += sa.intervened
                no_safe += sa.status == "no_safe_action"
                agent_steer, steer, cmd_speed = sa.agent_steer * max_steer, sa.steer, sa.speed
            else:
                agent_steer = steer = normalised_steer(action) * max_steer
                cmd_speed = speed if asked is None else asked
            obs, _, terminated, truncated, info = step_command(env, steer, cmd_speed)
            agent_log.append(agent_steer)
            steer_log.append(steer)
            speed_log.append(float(info.get("speed", math.nan)))
            px, py = info["pose"][0], info["pose"][1]
            path.append((px, py))
            progress = float(info.get("progress", progress))
            time_s = (k + 1) * period
            if recorder is not None:
                asked_speed = sa.agent_speed if sa is not None else cmd_speed
                recorder.after_step(agent_steer=agent_steer, agent_speed=asked_speed, steer=steer, speed=cmd_speed,
                                    supervised=sa, info=info, crashed=bool(info.get("collision") or terminated),
                                    lap_completed=not partial and int(info.get("laps", 0)) >= 1)
            if info.get("collision") or terminated:  # the environment terminates on collisions
                crashed = True
                break
            if partial and progress >= goal_m:
                completed = True
                break
            if not partial and info.get("laps", 0) >= 1:
                completed = True
                time_s = float(info.get("lap_time") or time_s)
                break
            if truncated:
                break
            if sa is not None and stopped_for_good(sa.status, speed_modes, info.get("speed", math.inf)):
                break  # a time-out now rather than at the limit
        if first < 0:
            alone = progress
        results.append(LapResult(
            start_s=s0, completed=completed, crashed=crashed, timed_out=not (completed or crashed),
            time_s=time_s, path=np.asarray(path, dtype=np.float64), steering=np.asarray(steer_log),
            agent_steering=np.asarray(agent_log), interventions=interventions, no_safe_action=no_safe,
            first_intervention=first, alone_m=alone, speeds=np.asarray(speed_log, dtype=np.float64),
        ))
    return results


def summarise(laps: list[LapResult], map_name: str | None = None, with_supervisor: bool = False) -> dict:
    """The paper's metrics of a set of test laps (see the module docstring)."""
    if not laps:
        raise SupsafeError("no test laps to summarise")
    done = [lap for lap in laps if lap.completed]
    basis = done or laps
    lap_time = float(np.mean([lap.time_s for lap in done])) if done else None
    key = (map_name or "").lower()
    nlt = None
    if lap_time is not None and key in M.PAPER_MEAN_LAP_TIME_S:
        nlt = M.normalised_lap_time(lap_time, key)
    steering = np.concatenate([lap.steering for lap in laps]) if laps else np.zeros(0)
    basis_speeds = np.concatenate([lap.speeds for lap in basis])
    all_speeds = np.concatenate([lap.speeds for lap in laps])
    return {
        "map": map_name,
        "with_supervisor": bool(with_supervisor),
        "laps": len(laps),
        "completed": len(done),
        "success_rate": M.success_rate(len(done), len(laps)),
        "lap_time_s": lap_time,
        "normalised_lap_time": nlt,
        "distance_m": float(np.mean([lap.distance for lap in basis])),
        "mean_abs_steering": M.mean_abs_steering(steering),
        "total_curvature": float(np.mean([lap.total_curvature for lap in basis])),
        "crashes": sum(lap.crashed for lap in laps),
        "timeouts": sum(lap.timed_out for lap in laps),
        "interventions_per_lap": float(np.mean([lap.interventions for lap in laps])),
        "no_safe_action": sum(lap.no_safe_action for lap in laps),
        "mean_speed_m_s": _or_none(M.mean_speed(basis_speeds)),
        "max_speed_m_s": _or_none(M.max_speed(all_speeds)),
    }


def _or_none(value: float) -> float | None:
    """JSON has no NaN: a figure of no steps is None."""
    return None if math.isnan(value) else float(value)


def evaluate_agent(agent, track_map, config: EvalConfig | None = None, supervisor=None, env=None, recorder=None,
                   max_speed: float | None = None, speed: float | None = None):
    """Test laps of a TD3 agent's deterministic policy; returns ``(metrics, laps)``. ``recorder``: see
    :func:`run_laps`. For the environment made when ``env`` is not given: ``max_speed``, the agent
    chooses its speed up to it (the agent must have been trained so); ``speed``, the constant speed of
    a steering-only agent (a run's ``TrainConfig.speed``; None: the environment's 2 m/s)."""
    config = (config or EvalConfig()).validate()
    own_env = env is None
    if env is None:
        # run_laps applies its own limit
        env = F1TenthEnv(track_map=track_map, time_limit=None, **speed_options(max_speed, speed))
    act_dim = int(np.prod(env.action_space.shape))
    if agent.act_dim != act_dim:
        raise SupsafeError(
            f"the agent acts with {agent.act_dim} numbers, the environment takes {act_dim} "
            "(an agent that chooses its speed needs max_speed, one that steers only must not have it)")
    obs_dim = int(np.prod(env.observation_space.shape))
    if agent.obs_dim != obs_dim:
        raise SupsafeError(
            f"the agent was trained on observations of size {agent.obs_dim}, the environment gives {obs_dim}"
        )
    try:
        laps = run_laps(lambda o: agent.act(o, explore=False), env, track_map, config, supervisor=supervisor,
                        recorder=recorder)
    finally:
        if own_env:
            env.close()
    return summarise(laps, track_map.name, with_supervisor=supervisor is not None), laps


class Validator:
    """Validation laps that score a policy for agent selection during training
    (:attr:`supsafe.rl.train_config.TrainConfig.select_every`).

    ``laps`` laps of the deterministic policy, each over ``lap_fraction`` of the centerline, start
    at arc lengths drawn uniformly along it from ``seed`` (fixed for the validator's life, so every
    snapshot drives the same laps, and almost surely none of them where a test lap of
    :func:`run_laps` starts). Many short laps test more starts for the same driving: a policy that
    fails, fails in the first seconds after a start it has not met before or at one corner, and
    ``laps * lap_fraction`` still covers the whole track that many times.

    With ``supervisor`` the laps run with it on, as on the real car: nothing can crash, and a lap
    completed without any intervention is exactly the lap the policy drives alone (the supervisor
    only ever replaces actions), so ``clean_laps`` counts laps the policy provably completes
    without it. Without a supervisor (the baseline, in simulation) a clean lap is a completed one.

    :meth:`score` returns ``laps``, ``clean_laps``, ``interventions_per_lap``, ``alone_fraction``
    (mean fraction of a lap driven before the first intervention or crash), ``crashes`` and
    ``lap_time_s`` (mean over clean laps, None without any); :meth:`rank` orders scores: more clean
    laps first, then fewer interventions per lap, then a longer drive alone. ``time_limit_s`` is a
    full lap's limit (scaled by ``lap_fraction``; None: 3x the lap's length at the driving speed)."""

    def __init__(self, env, track_map, supervisor=None, laps: int = 20, seed: int = 0,
                 time_limit_s: float | None = None, lap_fraction: float = 0.25) -> None:
        positive_int("validation laps", laps)
        if track_map.centerline is None:
            raise SupsafeError(f"map '{track_map.name}' has no centerline: validation laps need one; "
                               + missing_centerline_hint(track_map.yaml_path))
        self.env, self.track_map, self.supervisor = env, track_map, supervisor
        length = float(track_map.centerline.length)
        # Own stream (not the training's): validation never changes what training draws.
        rng = np.random.default_rng(np.random.SeedSequence((int(seed), 0x7A11D)))
        self.starts = tuple(float(v) for v in np.sort(rng.uniform(0.0, length, int(laps))))
        limit = None if time_limit_s is None else float(time_limit_s) * float(lap_fraction)
        self.config = EvalConfig(start_s=self.starts, time_limit_s=limit, lap_fraction=lap_fraction).validate()
        self._goal_m = float(lap_fraction) * length

    @property
    def with_supervisor(self) -> bool:
        return self.supervisor is not None

    def score(self, policy: Callable[[np.ndarray], np.ndarray]) -> dict:
        laps = run_laps(policy, self.env, self.track_map, self.config, supervisor=self.supervisor)
        clean = [lap for lap in laps if lap.completed and lap.interventions == 0]
        return {
            "laps": len(laps),
            "clean_laps": len(clean),
            "interventions_per_lap": float(np.mean([lap.interventions for lap in laps])),
            "alone_fraction": float(np.mean([min(1.0, max(0.0, lap.alone_m) / self._goal_m) for lap in laps])),
            "crashes": sum(lap.crashed for lap in laps),
            "lap_time_s": float(np.mean([lap.time_s for lap in clean])) if clean else None,
        }

    @staticmethod
    def rank(score: dict) -> tuple:
        """Sort key of a :meth:`score` (larger is better)."""
        return (score["clean_laps"], -score["interventions_per_lap"], score["alone_fraction"])


def _speed_settings(config, max_speed, speeds, mu, modes=None, profile=None):
    """The run's speed and kernel settings (a :class:`~supsafe.rl.train_config.TrainConfig`) with the given
    ones replacing them; checked."""
    base = config if config is not None else TrainConfig()
    chosen = TrainConfig(max_speed=base.max_speed if max_speed is None else max_speed,
                         speeds=base.speeds if speeds is None else speeds, mu=base.mu if mu is None else mu,
                         kernel_cells_per_metre=base.kernel_cells_per_metre, kernel_headings=base.kernel_headings,
                         kernel_modes=base.kernel_modes if modes is None else modes,
                         kernel_profile=base.kernel_profile if profile is None else profile, td3=base.td3)
    chosen.validate_speed()
    return chosen


def save_laps(path, laps: list[LapResult]) -> Path:
    """The test laps' paths and steering as an ``.npz`` (for plots)."""
    path = Path(path)
    arrays = {}
    for k, lap in enumerate(laps):
        arrays[f"path_{k}"] = lap.path
        arrays[f"steering_{k}"] = lap.steering
        arrays[f"speeds_{k}"] = lap.speeds
    arrays["completed"] = np.array([lap.completed for lap in laps])
    arrays["crashed"] = np.array([lap.crashed for lap in laps])
    arrays["time_s"] = np.array([lap.time_s for lap in laps])
    # numpy's stub lets **kwds fill the keyword allow_pickle: bool (numpy >= 2 only; our floor is 1.22).
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
    return path


def load_laps(path) -> dict:
    """What :func:`save_laps` wrote: ``paths`` (list of [N, 2]), ``steering``, ``speeds`` (the measured speed
    after each step; empty arrays in files written before it was saved), ``completed``, ``crashed``, ``time_s``."""
    with np.load(path) as data:
        n = len(data["completed"])
        return {
            "paths": [data[f"path_{k}"] for k in range(n)],
            "steering": [data[f"steering_{k}"] for k in range(n)],
            "speeds": [data[f"speeds_{k}"] if f"speeds_{k}" in data else np.zeros(0) for k in range(n)],
            "completed": data["completed"],
            "crashed": data["crashed"],
            "time_s": data["time_s"],
        }


def evaluate_run(
    run_dir,
    *,
    map_name: str | None = None,
    laps: int | None = None,
    with_supervisor: bool = False,
    kernel_profile: str | None = None,
    kernel=None,
    last: bool = False,
    write: bool = True,
    despeckle: int | None = None,
    log_format: str | None = None,
    max_speed: float | None = None,
    speeds: int | None = None,
    mu: float | None = None,
    modes: int | None = None,
) -> dict:
    """Evaluate the agent of a training run directory (``agent.pt``, the run's result, else
    ``checkpoint.pt``; with ``last``, ``agent_last.pt``, the agent trained last of a run with agent
    selection) or of a checkpoint file. Writes ``eval[-last][-MAP][-supervised].json`` and the
    laps' ``.npz`` beside it. Returns ``{"metrics", "laps", "path"}``. ``kernel`` (a kernel file or a
    loaded kernel) is the supervisor's with ``with_supervisor``, instead of the cached one of the profile.
    ``despeckle`` is load_map's (None: the run's, on the run's map). ``log_format="mcap"`` records the
    laps as a ROS 2 bag, ``eval<suffix>_bag/`` (:mod:`supsafe.logs.eval_recorder`; a run directory only).
    ``max_speed``, ``speeds``, ``mu``: an agent that chooses its speed and its supervisor's speed kernel
    (None: the run's; an agent file alone that chooses its speed needs ``max_speed``); ``modes``: the steering
    levels of the supervisor's kernel (None: the run's; not with ``kernel``, which holds its own)."""
    if log_format not in (None, "mcap"):
        raise SupsafeError(f"unknown evaluation log format {log_format!r} (expected mcap; the laps' own files are "
                           "always written)")
    run = Path(run_dir)
    config = None
    if run.is_dir():
        config = load_run_config(run)
        if last:
            ckpt_path = run / LAST_AGENT_FILE
            if not ckpt_path.is_file():
                raise SupsafeError(f"{run}: no agent_last.pt: the run had no agent selection (its agent.pt is the "
                                   "last agent) or has not finished")
        else:
            ckpt_path = run / AGENT_FILE
        if not ckpt_path.is_file():
            ckpt_path = run / CHECKPOINT_FILE
        if not ckpt_path.is_file():
            raise SupsafeError(f"{run}: no agent.pt or checkpoint.pt: the run has not saved an agent yet")
    elif run.is_file():
        if last:
            raise SupsafeError(f"{run}: 'last' needs a run directory, not an agent file")
        ckpt_path = run
    else:
        raise SupsafeError(f"{run}: no such run directory or agent file")
    name = map_name or (config.map if config is not None else None)
    if name is None:
        raise SupsafeError(f"{run}: an agent file alone does not say its map: give --map")
    if despeckle is None and config is not None and name == config.map:
        despeckle = config.despeckle
    track_map = load_map(name, despeckle=despeckle, require_centerline=True)
    if modes is not None and kernel is not None:
        raise SupsafeError("modes build the supervisor's kernel: a kernel file holds its own steering levels")
    speed = _speed_settings(config, max_speed, speeds, mu, modes, kernel_profile)
    # run_laps applies its own limit; a steering-only agent drives at the speed it trained at
    env = F1TenthEnv(track_map=track_map, time_limit=None,
                     **speed_options(speed.max_speed, config.speed if config is not None else None))
    try:
        obs_dim = int(np.prod(env.observation_space.shape))
        act_dim = int(np.prod(env.action_space.shape))
        agent = load_checkpoint(ckpt_path, obs_dim=obs_dim, act_dim=act_dim).agent
        ecfg = EvalConfig(
            laps=laps if laps is not None else (config.eval_laps if config is not None else 20),
            with_supervisor=with_supervisor,
            time_limit_s=config.eval_time_limit_s if config is not None else None,
        )
        supervisor = None
        if with_supervisor:
            supervisor = make_supervisor(track_map, kernel, profile=speed.kernel_profile,
                                         cache_dir=config.kernel_cache_dir if config is not None else None,
                                         params=None if kernel is not None else speed.supervisor_kernel_params())
        same_map = config is None or map_name is None or map_name == config.map
        suffix = (("-last" if last else "") + ("" if same_map else f"-{track_map.name}")
                  + ("-supervised" if with_supervisor else ""))
        recorder = None
        if log_format == "mcap":
            if not (write and config is not None):
                raise SupsafeError(f"{run}: the laps' bag is written into a run directory: give one")
            recorder = EvalBag(run / f"eval{suffix}_bag", f"eval{suffix}.mcap")
        try:
            metrics, lap_results = evaluate_agent(agent, track_map, ecfg, supervisor=supervisor, env=env,
                                                  recorder=recorder)
        finally:
            if recorder is not None:
                recorder.close()
    finally:
        env.close()
    out_path = None
    if write and config is not None:  # a run directory (its config was loaded): write beside it
        out_path = run / f"eval{suffix}.json"
        out_path.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        save_laps(run / f"eval{suffix}_laps.npz", lap_results)
    return {"metrics": metrics, "laps": lap_results, "path": out_path}
