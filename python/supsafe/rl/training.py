"""Training loops: TD3 with the safety supervisor (the paper's reformulation) and the conventional
baseline, on the simulator.

One loop serves both methods; what differs is the wrapper around the environment:

* ``method="supervisor"``: :class:`~supsafe.sim.wrappers.SupervisorWrapper`. The only reward is -1 when
  the supervisor intervenes, which also ends the learner's episode (a terminal transition) without
  resetting the car.
* ``method="baseline"``: :class:`~supsafe.sim.wrappers.BaselineReward`. Progress reward, +1 per lap,
  -1 and a reset on a crash; episodes are also truncated after ``baseline_max_episode_steps``.

With ``max_speed`` (:class:`~supsafe.rl.train_config.TrainConfig`) the agent chooses its speed too: the
environment's action is (steer, speed) with the speed in the observation, TD3's action is 2-D, and the
supervisor's kernel has (steering, speed) modes up to ``max_speed`` (built once per map and parameters
through the kernel cache, :func:`~supsafe.rl.train_config.speed_kernel_params`). The rewards are the same:
-1 at an intervention for the supervised method (nothing rewards speed there), progress for the baseline;
``progress_reward`` > 0 adds the baseline's progress term to the supervised reward
(:mod:`supsafe.rl.progress_reward`, the speed study's choice; off by default).

Two update schedules: ``"every_step"`` (one TD3 update after every environment step, the simulation
study) and ``"paper"`` (collect ``car_period`` steps, then ``car_period`` updates — the real car stopped
every 20 steps to train; ``"car"``, its old name, is deprecated).

Agent selection (``select_every`` > 0; off by default, as in the paper, where the agent trained last
is the result): TD3's actor changes a lot from one update to the next, and a policy that drove well
a few hundred steps ago can fail a corner after the next updates (measured on MCO, seed 2: the last
actor completed 0 of 20 test laps, the snapshots taken every 500 steps from step 1500 to 5500 all
completed 20 of 20). Every ``select_every`` steps, and at the end, two candidate policies drive
``select_laps`` validation laps of ``select_lap_fraction`` of the track
(:class:`~supsafe.rl.evaluation.Validator`, starts drawn from the seed, not the test laps' starts):
the online actor and the target actor (its Polyak average, tau = 0.005, i.e. over about the last 200
actor updates). The best-ranked candidate of the run is kept: most laps completed alone, then fewest
interventions per lap, then the longest drive alone, then the latest. The supervised method
validates with the supervisor on (no crash; an intervention-free lap is exactly the lap the policy
drives alone), so the protocol runs on a real car too; the baseline validates without it (it trains
in simulation, where a crash costs nothing).

A run directory holds ``config.json``, the per-step log (``log.csv`` or ``log.jsonl``: agent action,
applied action, intervention, reward, pose, ...), ``checkpoint.pt`` (agent, replay buffer, RNG
states, the environment's state, the selection so far and the log's offset, written every
``checkpoint_every`` steps), ``agent.pt`` (the result: the selected agent, or the last one when
selection is off), ``agent_last.pt`` (the last agent, when selection is on) and ``summary.json``.
The layout is :mod:`supsafe.rl.run_dir`'s, the log :mod:`supsafe.rl.step_log`'s; progress,
TensorBoard, selection and checkpoints run as :mod:`supsafe.rl.callbacks`. An interrupted run
resumed with ``train(config, resume=True)`` continues from its last checkpoint:
the log is cut back to what that checkpoint had written, so no logged step is lost or duplicated,
and the continuation (selection included) is the same as an uninterrupted run's.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import SupsafeError
from ..logs.mcap_step_log import McapStepLog
from ..safety.kernel_cache import get_kernel
from ..safety.supervisor import make_supervisor
from ..sim.env import F1TenthEnv
from ..sim.env_options import speed_options
from ..sim.wrappers import BaselineReward, SupervisorWrapper, restore_env
from ..track.maps import load_map
from .callbacks import (
    AgentSelection,
    CallbackList,
    Checkpointing,
    Counters,
    ProgressBar,
    RunState,
    StepFunction,
    TensorboardScalars,
    tensorboard_writer,
)
from .checkpoint import load_checkpoint
from .evaluation import Validator
from .progress_reward import SupervisedProgressReward
from .run_dir import load_run_config, prepare_run_dir, run_files
from .step_log import LOG_COLUMNS, StepLog, read_log
from .td3 import TD3
from .train_config import DEFAULT_SELECT_ROUNDS, METHODS, SCHEDULES, SUPERVISED_UPDATE_EVERY, TrainConfig, select_every

__all__ = [
    "METHODS",
    "SCHEDULES",
    "LOG_COLUMNS",
    "TrainConfig",
    "train",
    "read_log",
    "load_run_config",
    "run_files",
    "make_training_env",
    "make_validator",
    "select_every",
    "DEFAULT_SELECT_ROUNDS",
    "SUPERVISED_UPDATE_EVERY",
]


# ---------------------------------------------------------------------------------------------
# environment


def make_training_env(config: TrainConfig, track_map=None, supervisor=None, kernel=None):
    """The environment a run trains on, wrapped for its method; returns ``(env, supervisor)``.
    ``kernel`` (a loaded :class:`~supsafe._core.ViabilityKernel`) saves loading it again."""
    if track_map is None:
        track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
    if config.method != "supervisor":
        # No time limit: the baseline's episodes are truncated by its wrapper.
        env = F1TenthEnv(track_map=track_map, time_limit=None, **env_speed(config))
        return BaselineReward(env, max_episode_steps=config.baseline_max_episode_steps), supervisor
    if supervisor is None:
        supervisor = make_supervisor(
            track_map, kernel, profile=config.kernel_profile, cache_dir=config.kernel_cache_dir,
            params=None if kernel is not None else config.supervisor_kernel_params(),
        )
    resolve_speed(config, supervisor)
    # No time limit: a supervised car drives on for the whole run.
    env = F1TenthEnv(track_map=track_map, time_limit=None, **env_speed(config))
    supervised = SupervisorWrapper(env, supervisor)
    if config.progress_reward or config.step_cost:  # the speed study's supervised reward (off by default: the paper's)
        return SupervisedProgressReward(supervised, config.progress_reward, unit=config.progress_reward_unit,
                                        step_cost=config.step_cost), supervisor
    return supervised, supervisor


def resolve_speed(config: TrainConfig, supervisor) -> None:
    """Set ``config.speed`` (None) to the constant speed ``supervisor``'s kernel certifies, which the
    supervised car drives at; refuse another given speed. A speed kernel leaves it (max_speed runs)."""
    if config.max_speed is not None or bool(getattr(supervisor, "speed_modes", False)):
        return
    certified = float(supervisor.speed)
    if config.speed is not None and not math.isclose(float(config.speed), certified, rel_tol=1e-9):
        raise SupsafeError(f"speed {config.speed:g} m/s: the supervisor's kernel certifies {certified:g} m/s only "
                           "(leave the speed out, or give a kernel built at that speed)")
    config.speed = certified


def env_speed(config: TrainConfig) -> dict:
    """The environment's speed options of a run: its ``max_speed``, or its constant ``speed`` when set."""
    return speed_options(config.max_speed, config.speed)


def make_validator(config: TrainConfig, track_map=None, kernel=None):
    """The :class:`~supsafe.rl.evaluation.Validator` of a run's agent selection: its own environment
    (and its own supervisor, so validation never touches the training car's state), the run's
    seed, ``select_laps`` laps, with or without the supervisor as the config says."""
    if track_map is None:
        track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
    supervisor = None
    if config.validates_with_supervisor:
        supervisor = make_supervisor(track_map, kernel, profile=config.kernel_profile,
                                     cache_dir=config.kernel_cache_dir,
                                     params=None if kernel is not None else config.supervisor_kernel_params())
    # the validator applies its own limit
    env = F1TenthEnv(track_map=track_map, time_limit=None, **env_speed(config))
    return Validator(env, track_map, supervisor, laps=config.select_laps, seed=int(config.seed),
                     time_limit_s=config.eval_time_limit_s, lap_fraction=config.select_lap_fraction)


def _default_env(config: TrainConfig, selection: bool):
    """The training environment and, when ``selection``, the validator, sharing one kernel."""
    track_map = load_map(config.map, despeckle=config.despeckle, require_centerline=True)
    kernel = None
    if config.method == "supervisor" or (selection and config.validates_with_supervisor):
        kernel, _ = get_kernel(track_map, config.supervisor_kernel_params(), profile=config.kernel_profile,
                               cache_dir=config.kernel_cache_dir)
    env, _ = make_training_env(config, track_map, kernel=kernel)
    validator = make_validator(config, track_map, kernel) if selection else None
    return env, validator


# ---------------------------------------------------------------------------------------------
# the loop


def train(
    config: TrainConfig,
    *,
    resume: bool = False,
    force: bool = False,
    env=None,
    validator=None,
    callback: Callable[[int, dict], None] | None = None,
) -> dict:
    """Train one agent; returns the summary (also written to ``summary.json``).

    ``resume`` continues the run in ``config.out_dir`` from its last checkpoint (to ``config.steps``
    in all); ``force`` replaces a previous run there. ``env`` overrides the environment (already
    wrapped for the method); with agent selection on, a given ``env`` needs a ``validator``
    (:class:`~supsafe.rl.evaluation.Validator`; built from the config when ``env`` is not given).
    ``callback(step, info)`` is called after every step (tests use it to interrupt a run).

    Summary keys: ``steps``, ``training_crashes``, ``interventions``, ``no_safe_action``, ``laps``,
    ``episodes``, ``updates``, ``reward_sum``, ``wall_s`` (all segments of a resumed run) and the
    run's ``map``, ``method``, ``seed``, ``out_dir``; ``selection`` (None when off: the selected
    round's step, actor and validation score, the rounds run, their wall time) and
    ``selection_history`` (every candidate's score). ``agent`` is the resulting
    :class:`~supsafe.rl.td3.TD3` (the selected one when selection is on) and ``last_agent`` the agent
    trained last (neither in ``summary.json``).
    """
    config.validate()
    selecting = config.select_every > 0
    if selecting and env is not None and validator is None:
        raise SupsafeError("agent selection (select_every > 0) with a given env needs a validator "
                           "(supsafe.rl.evaluation.Validator), or set select_every=0")
    out = prepare_run_dir(config, resume, force)
    if env is None:
        env, built = _default_env(config, selecting)
        validator = validator or built
    selection = AgentSelection(validator, config) if selecting else None
    run = _start_run(config, env, out, resume, selection)
    callbacks = CallbackList([TensorboardScalars(), ProgressBar(config.progress, f"train {config.method}"), selection,
                              StepFunction(callback) if callback is not None else None,
                              Checkpointing(config.checkpoint_every, config.steps)])
    callbacks.on_training_start(run)
    try:
        while run.counters.step < config.steps:
            t = run.counters.step
            info = _env_step(run, t)
            _learn(run, t)
            callbacks.on_step(run, t, info)
    except BaseException:
        # Keep what was logged (a resume cuts the log back to the last checkpoint anyway).
        if run.log is not None:
            run.log.close()
        raise
    finally:
        callbacks.on_training_end(run)
    return _finish_run(run)


def _start_run(config: TrainConfig, env, out: Path | None, resume: bool,
               selection: AgentSelection | None) -> RunState:
    """A new run's state, or the state of the run's last checkpoint when resuming (``out`` is not
    None then: :func:`~supsafe.rl.run_dir.prepare_run_dir` refuses to resume without it)."""
    files = run_files(out, config.log_format) if out is not None else None
    obs_dim = int(np.prod(env.observation_space.shape))
    act_dim = int(np.prod(env.action_space.shape))
    if resume and files is not None and files["checkpoint"].is_file():
        return _resumed_run(config, env, out, files, selection, obs_dim, act_dim)
    if resume and files is not None and files["log"].is_file():
        raise SupsafeError(f"{out}: the run has a log but no checkpoint; it cannot be resumed (use --force to restart)")
    agent = TD3(obs_dim, act_dim, config.agent_config())
    buffer = agent.make_buffer(min(config.td3.buffer_size, max(config.steps, 1)))
    log = None
    if files is not None:
        files["config"].write_text(json.dumps(config.to_dict(), indent=2) + "\n", encoding="utf-8")
        log = _open_log(files["log"], config.log_format)
    obs, _ = env.reset(seed=int(config.seed))
    return RunState(config=config, agent=agent, buffer=buffer, env=env, obs=obs, log=log, files=files, out_dir=out,
                    selection=selection, writer=_writer(config, out))


def _resumed_run(config: TrainConfig, env, out: Path | None, files: dict, selection: AgentSelection | None,
                 obs_dim: int, act_dim: int) -> RunState:
    """The state of the run's last checkpoint, ``env`` restored to it and the log cut back to it."""
    ckpt = load_checkpoint(files["checkpoint"], obs_dim=obs_dim, act_dim=act_dim,
                           torch_threads=config.td3.torch_threads)
    if ckpt.buffer is None:
        raise SupsafeError(f"{files['checkpoint']}: checkpoint has no replay buffer; cannot resume")
    extra = ckpt.extra
    counters = Counters(**extra["counters"])
    log = _open_log(files["log"], config.log_format, offset=int(extra["log_bytes"]), steps=counters.step)
    env.reset(seed=int(config.seed))  # builds the episode machinery; the state is then restored
    restore_env(env, extra["env"])
    if selection is not None and extra.get("selection") is not None:
        selection.restore(extra["selection"])
    return RunState(config=config, agent=ckpt.agent, buffer=ckpt.buffer, env=env,
                    obs=np.asarray(extra["obs"], dtype=np.float32), needs_reset=bool(extra["needs_reset"]),
                    counters=counters, log=log, files=files, out_dir=out, selection=selection,
                    writer=_writer(config, out), wall_before=counters.wall_s)


def _open_log(path: Path, fmt: str, offset: int | None = None, steps: int = 0):
    """The run's per-step log: a :class:`StepLog`, or a bag (``mcap``). Resuming (``offset`` given)
    keeps what the checkpoint had: the log's first ``offset`` bytes, or the bag's first ``steps`` steps."""
    if fmt == "mcap":
        return McapStepLog(path, LOG_COLUMNS, resume_below=None if offset is None else steps)
    return StepLog(path, fmt, offset=offset)


def _writer(config: TrainConfig, out: Path | None):
    if out is None or not config.tensorboard:
        return None
    return tensorboard_writer(run_files(out)["tensorboard"])


def _env_step(run: RunState, t: int) -> dict:
    """One environment step from ``run.obs``: act, store the transition, count and log it."""
    config, agent, env, c = run.config, run.agent, run.env, run.counters
    if run.needs_reset:
        run.obs, _ = env.reset()
        run.needs_reset = False
    obs = run.obs
    action = (agent.random_action() if t < config.td3.learning_starts
              else agent.act(obs, explore=True, noise=config.exploration_noise_at(t)))
    bag = run.log if isinstance(run.log, McapStepLog) else None
    if bag is not None:
        bag.before_step(env, obs, action)  # the state and FIFO the supervisor is about to check
    next_obs, reward, terminated, truncated, info = env.step(action)
    run.buffer.add(obs, action, reward, next_obs, terminated)
    reward = float(reward)
    collision = bool(info.get("collision", False))
    intervened = bool(info.get("intervened", False))
    c.crashes += collision
    c.interventions += intervened
    c.no_safe_action += info.get("supervisor_status") == "no_safe_action"
    c.laps += int(info.get("lap_completed", False))
    c.reward_sum += reward
    run.reward, run.intervened = reward, intervened
    if run.log is not None:
        max_steer = float(getattr(env.unwrapped, "max_steer", 0.4))
        agent_action = info.get("agent_action", action)
        applied = info.get("applied_action", action)
        pose = info.get("pose", (math.nan, math.nan, math.nan))
        row = (
            t, c.episode,
            float(agent_action[0]) * max_steer, float(applied[0]) * max_steer,
            float(info.get("applied_speed", info.get("speed_command", math.nan))),
            int(intervened), info.get("supervisor_status", ""), reward,
            int(terminated), int(truncated), int(collision),
            float(pose[0]), float(pose[1]), float(pose[2]), float(info.get("speed", math.nan)),
            int(info.get("laps", 0)), float(info.get("progress", math.nan)),
        )
        if isinstance(run.log, McapStepLog):
            run.log.add_step(row, info)
        else:
            run.log.add(row)
    run.obs = next_obs
    if terminated or truncated:
        c.episode += 1
        run.needs_reset = True
    c.step = t + 1
    return info


def _learn(run: RunState, t: int) -> None:
    """The updates the schedule runs after step ``t``: one every ``update_every`` steps, or
    ``car_period`` after every ``car_period`` steps (the paper schedule)."""
    config, c = run.config, run.counters
    run.stats = None
    if t + 1 <= config.td3.learning_starts:
        return
    n = config.car_period if config.schedule == "paper" else 1
    every = config.car_period if config.schedule == "paper" else config.update_every
    if (t + 1) % every == 0:
        run.stats = run.agent.update(run.buffer, n)
        c.updates += n
        if isinstance(run.log, McapStepLog):
            run.log.add_updates(t, c.episode, n, run.stats)


def _finish_run(run: RunState) -> dict:
    """The summary, and the run's final files: checkpoint, agent(s), summary.json."""
    config, c, selection, agent = run.config, run.counters, run.selection, run.agent
    run.update_wall()
    summary = {
        "steps": c.step,
        "training_crashes": c.crashes,
        "interventions": c.interventions,
        "no_safe_action": c.no_safe_action,
        "laps": c.laps,
        "episodes": c.episode,
        "updates": c.updates,
        "reward_sum": c.reward_sum,
        "wall_s": c.wall_s,
        "map": os.fspath(config.map),
        "method": config.method,
        "seed": int(config.seed),
        "out_dir": None if run.out_dir is None else str(run.out_dir),
        "selection": None,
        "selection_history": [],
    }
    result = agent
    if selection is not None:
        summary["selection_history"] = selection.history
        summary["selection"] = selection.summary(config)
        if selection.best_params is not None:
            result = agent.with_actor(selection.best_params)
    files, log = run.files, run.log
    if files is not None and log is not None:  # the run keeps its files (an out_dir was given)
        Checkpointing.save(run)
        log.close()
        result.save(files["agent"], extra={"summary": summary, "config": config.to_dict()})
        if selection is not None:
            agent.save(files["agent_last"], extra={"summary": summary, "config": config.to_dict()})
        files["summary"].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    summary["agent"] = result
    summary["last_agent"] = agent
    return summary
