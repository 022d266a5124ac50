"""What determines a training run: :class:`TrainConfig` (saved as ``config.json`` in the run
directory) and the names its fields take."""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any

from ..errors import SupsafeError
from ..safety.kernel import kernel_params
from ..track.maps import DEFAULT_MAP
from ..validation import known_fields, non_negative_int, positive_int

__all__ = ["METHODS", "SCHEDULES", "LOG_FORMATS", "TrainConfig", "select_every", "DEFAULT_SELECT_ROUNDS",
           "SUPERVISED_UPDATE_EVERY", "SPEED_STEP", "default_speeds", "speed_kernel_params"]

METHODS = ("supervisor", "baseline")
#: Update schedules: ``"every_step"`` (one TD3 update every ``update_every`` steps, the simulation
#: study) and ``"paper"`` (the paper's car schedule: ``car_period`` steps, then ``car_period`` updates —
#: the same schedule the online trainer calls ``"paper"``).
SCHEDULES = ("every_step", "paper")
#: Old schedule names, accepted with a DeprecationWarning for one release.
DEPRECATED_SCHEDULES = {"car": "paper"}
#: ``mcap``: a ROS 2 bag (``log.mcap`` + ``metadata.yaml``, :mod:`supsafe.logs.mcap_step_log`).
LOG_FORMATS = ("csv", "jsonl", "mcap")

#: Agent-selection rounds of `supsafe train` and of the study.
DEFAULT_SELECT_ROUNDS = 12
#: TD3 updates per step of supervised runs in `supsafe train`, the demo and the study: one every 4
#: steps (see :attr:`supsafe.studies.sim.StudyConfig.supervisor_update_every` for the measurements).
SUPERVISED_UPDATE_EVERY = 4


#: Speed levels per m/s of ``max_speed`` when ``speeds`` is not given, as `supsafe kernel build --max-speed`
#: chooses them (0.5 m/s bins).
SPEED_STEP = 0.5


def default_speeds(max_speed: float) -> int:
    """Speed levels of a speed kernel up to ``max_speed`` when none are given: one per 0.5 m/s, at least 2."""
    return max(2, round(float(max_speed) / SPEED_STEP))


def speed_kernel_params(max_speed: float, speeds: int | None = None, mu: float | None = None, **overrides):
    """The robust kernel's parameters with (steering, speed) modes up to ``max_speed`` [m/s]: ``speeds``
    levels (None: :func:`default_speeds`), friction ``mu`` (None: the vehicle model's), other fields
    as :func:`supsafe.safety.kernel.kernel_params` takes them."""
    return kernel_params("robust", speed=float(max_speed),
                         speeds=default_speeds(max_speed) if speeds is None else int(speeds), mu=mu, **overrides)


def select_every(steps: int, rounds: int) -> int:
    """Steps between selection rounds so that ``rounds`` rounds (the last at the end) fit in
    ``steps`` steps; 0 (no selection) for ``rounds`` <= 0."""
    return 0 if rounds <= 0 else max(-(-int(steps) // int(rounds)), 1)



def _td3_default():
    from .td3 import TD3Config  # torch: imported when a config is made, not when supsafe is

    return TD3Config()


@dataclass
class TrainConfig:
    """Everything that determines a training run (saved as ``config.json`` in the run directory)."""

    map: str = DEFAULT_MAP
    """Shipped map name or path to a map yaml (the map needs a centerline)."""
    method: str = "supervisor"
    """``"supervisor"`` (the paper's reformulation) or ``"baseline"`` (conventional shaped reward)."""
    steps: int = 6000
    """Environment steps (10 Hz planner periods) to train for."""
    seed: int = 0
    """Seed of the agent, its replay buffer and the environment."""
    out_dir: str | None = None
    """Run directory; ``None`` keeps nothing on disk (no log, no checkpoints)."""
    td3: Any = field(default_factory=_td3_default)
    """:class:`~supsafe.rl.td3.TD3Config` (the paper's hyperparameters by default). Its ``seed`` is
    replaced by :attr:`seed`."""
    schedule: str = "every_step"
    """``"every_step"``: one update per step; ``"paper"``: ``car_period`` steps then ``car_period``
    updates (the paper's on-car schedule; ``"car"``, its old name, is deprecated)."""
    car_period: int = 20
    """Steps collected (and updates run) per round of the ``"paper"`` schedule."""
    update_every: int = 1
    """``"every_step"`` schedule: one TD3 update every this many environment steps (1: an update
    per step). The paper gives no ratio for simulation; fewer updates let the actor change less
    between steps (see the study's settings)."""
    kernel_profile: str = "robust"
    """Viability-kernel profile of the supervisor: ``"robust"`` (sound) or ``"paper"``."""
    kernel_cache_dir: str | None = None
    """Where built kernels are cached (default: :func:`supsafe.safety.kernel_cache.default_cache_dir`)."""
    baseline_max_episode_steps: int = 3000
    """Baseline only: an episode is truncated (and the car reset) after this many steps."""
    eval_laps: int = 20
    """Test laps run by ``supsafe evaluate`` / the study after training."""
    eval_time_limit_s: float | None = None
    """Time limit of one test lap [s]; ``None``: 3x the centerline length at the driving speed."""
    log_format: str = "csv"
    """Per-step log format: ``"csv"``, ``"jsonl"`` or ``"mcap"`` (a ROS 2 bag, see docs/logs.md)."""
    checkpoint_every: int = 1000
    """Steps between checkpoints (and log flushes)."""
    progress: bool = True
    """Show a progress bar (tqdm when installed, else a line every few seconds)."""
    tensorboard: bool = True
    """Write TensorBoard scalars to ``<out_dir>/tensorboard`` when tensorboard is installed."""
    exploration_noise_final: float | None = None
    """Exploration schedule: the noise's std goes linearly from ``td3.exploration_noise`` (the
    paper's 0.1) at the first step to this value at the last; None keeps it constant (the paper).
    With the sound kernel, noise near its boundary keeps causing interventions late in a run."""
    select_every: int = 0
    """Steps between agent-selection rounds (see the module docstring); 0: no selection, the
    result is the agent trained last (the paper's protocol)."""
    select_laps: int = 20
    """Validation laps each candidate policy drives in a selection round."""
    select_lap_fraction: float = 0.25
    """Length of a validation lap as a fraction of the centerline (short laps from many starts)."""
    select_with_supervisor: bool | None = None
    """Validation laps with the supervisor on (True) or off (False); None: on for the supervised
    method, off for the baseline."""
    max_speed: float | None = None
    """The agent chooses its speed in [0, max_speed] m/s (a 2-D action, the speed in the observation, a
    supervisor over a kernel with speed modes up to it); None: the paper's constant 2 m/s."""
    speed: float | None = None
    """The constant speed [m/s] a steering-only agent drives at, in training, in its validation laps and
    in its test laps. None: the supervisor's kernel's for the supervised method (2 m/s unless the kernel
    chosen for a narrow map is slower), the environment's 2 m/s for the baseline. Training writes the
    speed it drove at into the run's ``config.json``, so that ``evaluate`` tests the agent at it."""
    speeds: int | None = None
    """Speed levels of the speed kernel (with ``max_speed``; None: one per 0.5 m/s)."""
    mu: float | None = None
    """Friction of the floor the speed kernel assumes (with ``max_speed``; None: the vehicle model's)."""
    kernel_cells_per_metre: float | None = None
    """Grid resolution of the speed kernel (with ``max_speed``; None: the robust profile's 40 cells/m).
    Coarser cells cut a speed kernel's build time and memory several times (the speed study uses 20)."""
    kernel_modes: int | None = None
    """Steering levels of the supervisor's kernel (with ``max_speed``: per speed level); None: the profile's
    (the robust profile at constant speed: the ones chosen for the map)."""
    kernel_headings: int | None = None
    """Heading bins of the speed kernel (with ``max_speed``; None: the robust profile's 61). The speed study
    raises it to 121 on a map whose speed kernel comes out empty or short of the centerline at 61."""
    progress_reward: float = 0.0
    """Supervised method only: add ``progress_reward`` x the baseline's progress term (the distance
    along the centerline as a fraction of a lap) to the reward of every step without an intervention
    (:class:`~supsafe.rl.progress_reward.SupervisedProgressReward`). 0 (default): the paper's reward, -1
    at an intervention and nothing else, which gives an agent that chooses its speed no reason to
    drive fast; the speed study sets 1 for its speed-choosing supervised agents."""
    progress_reward_unit: str = "lap"
    """What ``progress_reward`` pays for: ``"lap"`` (progress as a fraction of a lap, the baseline's term)
    or ``"metre"`` (progress in metres: the same weight means the same per metre on every map)."""
    step_cost: float = 0.0
    """Supervised method only: subtract this from the reward of every step without an intervention, so
    that standing still costs and a lap's reward rises as its time falls (0, default: none)."""
    despeckle: int | None = None
    """Isolated blobs of at most this many cells in the map's free space are made drivable
    (:func:`~supsafe.track.maps.load_map`'s ``despeckle``); None: the map yaml's (0 when it says none)."""

    def validate(self) -> TrainConfig:
        """Raise :class:`SupsafeError` naming the first bad field; return self."""
        from .td3 import TD3Config  # torch, see _td3_default

        if self.method not in METHODS:
            raise SupsafeError(f"unknown method '{self.method}' (expected one of: {', '.join(METHODS)})")
        if self.schedule in DEPRECATED_SCHEDULES:
            new = DEPRECATED_SCHEDULES[self.schedule]
            warnings.warn(f"schedule '{self.schedule}' is now called '{new}'; the old name goes in the next release",
                          DeprecationWarning, stacklevel=2)
            self.schedule = new
        if self.schedule not in SCHEDULES:
            raise SupsafeError(f"unknown schedule '{self.schedule}' (expected one of: {', '.join(SCHEDULES)})")
        if self.log_format not in LOG_FORMATS:
            raise SupsafeError(f"unknown log format '{self.log_format}' (expected one of: {', '.join(LOG_FORMATS)})")
        if self.kernel_profile not in ("robust", "paper"):
            raise SupsafeError(f"unknown kernel profile '{self.kernel_profile}' (expected robust or paper)")
        for name in ("steps", "car_period", "baseline_max_episode_steps", "eval_laps", "checkpoint_every",
                     "select_laps", "update_every"):
            positive_int(name, getattr(self, name))
        for name in ("seed", "select_every"):
            non_negative_int(name, getattr(self, name))
        if self.despeckle is not None:
            non_negative_int("despeckle", self.despeckle)
        self.validate_speed()
        self.validate_progress_reward()
        if self.schedule == "paper" and self.update_every != 1:
            raise SupsafeError("update_every applies to the every_step schedule (the paper schedule runs car_period "
                               "updates every car_period steps)")
        final = self.exploration_noise_final
        if final is not None and not (
            isinstance(final, (int, float)) and not isinstance(final, bool) and math.isfinite(final) and final >= 0
        ):
            raise SupsafeError(f"exploration_noise_final must be None or a non-negative number, got {final!r}")
        if not (isinstance(self.select_lap_fraction, (int, float)) and 0.0 < self.select_lap_fraction <= 1.0):
            raise SupsafeError(f"select_lap_fraction must be in (0, 1], got {self.select_lap_fraction!r}")
        if self.select_with_supervisor not in (None, True, False):
            raise SupsafeError(
                f"select_with_supervisor must be None, True or False, got {self.select_with_supervisor!r}")
        if self.eval_time_limit_s is not None and not (
            isinstance(self.eval_time_limit_s, (int, float)) and math.isfinite(self.eval_time_limit_s)
            and self.eval_time_limit_s > 0
        ):
            raise SupsafeError(f"eval_time_limit_s must be a positive number, got {self.eval_time_limit_s!r}")
        if not isinstance(self.map, (str, os.PathLike)) or not str(self.map):
            raise SupsafeError(f"map must be a map name or path, got {self.map!r}")
        if not isinstance(self.td3, TD3Config):
            raise SupsafeError(f"td3 must be a TD3Config, got {type(self.td3).__name__}")
        self.td3.validate()
        return self

    def validate_speed(self) -> None:
        """Raise :class:`SupsafeError` for a bad ``max_speed``, ``speeds`` or ``mu`` (part of :meth:`validate`)."""
        if self.speed is not None:
            if isinstance(self.speed, bool) or not isinstance(self.speed, (int, float)) \
                    or not (math.isfinite(self.speed) and self.speed > 0):
                raise SupsafeError(f"speed must be a positive number of m/s, got {self.speed!r}")
            if self.max_speed is not None:
                raise SupsafeError("speed is a steering-only agent's constant speed: not with max_speed (the agent "
                                   "chooses its speed)")
        v = self.max_speed
        if v is None:
            if any(getattr(self, f) is not None for f in ("speeds", "mu", "kernel_cells_per_metre", "kernel_headings")):
                raise SupsafeError("speeds, mu, kernel_cells_per_metre and kernel_headings are the speed kernel's: "
                                   "give max_speed too")
            if self.kernel_modes is not None:
                positive_int("kernel_modes", self.kernel_modes)
            return
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise SupsafeError(f"max_speed must be a positive number of m/s, got {v!r}")
        if self.kernel_headings is not None:
            positive_int("kernel_headings", self.kernel_headings)
        if self.speeds is not None:
            if positive_int("speeds", self.speeds) < 2:
                raise SupsafeError(f"speeds must be at least 2 (levels up to max_speed), got {self.speeds}")
        mu = self.mu
        if mu is not None and (isinstance(mu, bool) or not isinstance(mu, (int, float))
                               or not (math.isfinite(mu) and mu > 0)):
            raise SupsafeError(f"mu must be a positive number, got {mu!r}")
        if self.kernel_profile != "robust":
            raise SupsafeError("max_speed needs the robust kernel profile (the paper profile has no speed modes)")

    def validate_progress_reward(self) -> None:
        """Raise :class:`SupsafeError` for a bad ``progress_reward``, ``progress_reward_unit`` or ``step_cost``
        (part of :meth:`validate`)."""
        for name in ("progress_reward", "step_cost"):
            w = getattr(self, name)
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w >= 0):
                raise SupsafeError(f"{name} must be a non-negative number, got {w!r}")
            if w and self.method != "supervisor":
                raise SupsafeError(f"{name} is the supervised method's (the baseline's reward is progress already)")
        if self.progress_reward_unit not in ("lap", "metre"):
            raise SupsafeError(f"unknown progress_reward_unit {self.progress_reward_unit!r} (expected lap or metre)")

    def supervisor_kernel_params(self):
        """The supervisor's kernel parameters: the speed kernel's with ``max_speed``; else the profile's with
        ``kernel_modes`` steering levels when given, else None (the profile's, or for the robust profile the
        ones chosen for the map)."""
        if self.max_speed is None:
            return None if self.kernel_modes is None else kernel_params(self.kernel_profile, modes=self.kernel_modes)
        return speed_kernel_params(self.max_speed, self.speeds, self.mu, cells_per_metre=self.kernel_cells_per_metre,
                                   modes=self.kernel_modes, headings=self.kernel_headings)

    @property
    def validates_with_supervisor(self) -> bool:
        """Whether selection's validation laps run with the supervisor on."""
        if self.select_with_supervisor is None:
            return self.method == "supervisor"
        return bool(self.select_with_supervisor)

    def exploration_noise_at(self, step: int) -> float:
        """Std of the exploration noise at (0-based) ``step``: see :attr:`exploration_noise_final`."""
        start = float(self.td3.exploration_noise)
        if self.exploration_noise_final is None:
            return start
        frac = min(max(step / max(self.steps - 1, 1), 0.0), 1.0)
        return start + (float(self.exploration_noise_final) - start) * frac

    def agent_config(self):
        """The TD3 configuration actually used: ``td3`` with this run's seed."""
        return dataclasses.replace(self.td3, seed=int(self.seed))

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["td3"] = self.td3.to_dict()
        d["map"] = os.fspath(self.map)
        return d

    @classmethod
    def from_dict(cls, values: dict) -> TrainConfig:
        from .td3 import TD3Config  # torch, see _td3_default

        values = known_fields(cls, values)
        if isinstance(values.get("td3"), dict):
            values["td3"] = TD3Config.from_dict(values["td3"])
        return cls(**values).validate()
