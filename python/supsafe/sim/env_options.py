"""The options of supsafe's environments, in one validated dataclass that :class:`~supsafe.sim.env.F1TenthEnv`,
:class:`~supsafe.sim.vector_env.F1TenthVectorEnv` and :class:`~supsafe.sim.reality.RealityEnv` all take
(``F1TenthEnv(options=EnvOptions(...))``, or the same fields as keywords).

The defaults are the paper's setup: 20 beams scaled by 10 m, ±0.4 rad steering at a constant 2 m/s,
10 physics steps per env step, a 100 s time limit.

Choosing the speed is opt-in: ``max_speed=V`` makes the action (steer, speed) in [-1, 1]², steer
``a[0]·max_steer`` and speed ``(a[1] + 1) / 2 · V`` (−1 stops, 0 is V/2, +1 is V: see
:func:`speed_of_action`), and adds the car's measured speed to the observation as its last entry
(speed / V clipped to [0, 1]), so that the policy knows how fast it goes. The older ``speed_action=True``
(speed linear over ``speed_range``, observation without the speed) is kept as it was. Every bad value raises
:class:`~supsafe.errors.SupsafeError` naming the field, when the options are made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from ..errors import SupsafeError
from ..validation import float_in_range, int_in_range
from .simulator import SimSettings
from .vehicle import check_pose

__all__ = ["EnvOptions", "speed_of_action", "action_of_speed", "speed_options"]


@dataclass(frozen=True)
class EnvOptions:
    """How an environment observes, acts and simulates (see the module docstring)."""

    beams: int = 20                      #: observed beams, evenly spaced over the scan pattern
    range_scale: float = 10.0            #: observation = range / range_scale, clipped to [0, 1] [m]
    max_steer: float = 0.4               #: steering of action +1 [rad]
    speed: float = 2.0                   #: constant driving speed [m/s]
    speed_action: bool = False           #: a second action entry in [-1, 1] maps linearly onto speed_range
    speed_range: tuple = (0.5, 4.0)      #: [m/s], with speed_action
    max_speed: float | None = None       #: the agent chooses its speed in [0, max_speed] [m/s] (module docstring)
    substeps: int = 10                   #: physics steps per env step
    time_limit: float | None = 100.0  #: truncate after this many simulated seconds (None: never)
    start_pose: Any = None               #: (x, y, yaw); None: the centerline's start facing along it
    random_start: bool = False           #: draw the start along the centerline at each reset
    # The simulator (unused when ``settings`` is given):
    integrator: str = "RK4"              #: "RK4" or "Euler"
    vehicle: Any = None                  #: VehicleParams or a dict of overrides
    lidar_noise: float = 0.0             #: σ of the range noise [m]
    collision: str = "footprint"         #: "footprint", "ttc" (the full scan every physics step) or "off"
    footprint_margin: float = 0.0        #: [m]
    gym_compat: bool = False             #: f1tenth_gym's TTC rule, collision response and beam-angle table
    num_threads: int = 1                 #: threads over the cars of a vector env (0: all hardware threads)
    settings: SimSettings | None = None  #: a full SimSettings instead of the simulator options above

    def __post_init__(self) -> None:
        settings = self.sim_settings()
        # Normalised values (frozen: set through object.__setattr__, as SimSettings does).
        normal = {
            "beams": int_in_range("beams", self.beams, 1, settings.num_beams),
            "range_scale": float_in_range("range_scale", self.range_scale, lo=0.0, lo_open=True),
            "max_steer": float_in_range("max_steer", self.max_steer, lo=0.0, lo_open=True),
            "speed": float_in_range("speed", self.speed),
            "speed_action": bool(self.speed_action),
            "speed_range": _speed_range(self.speed_range),
            "max_speed": None if self.max_speed is None
            else float_in_range("max_speed", self.max_speed, lo=0.0, lo_open=True),
            "substeps": int_in_range("substeps", self.substeps, 1),
            "time_limit": None if self.time_limit is None
            else float_in_range("time_limit", self.time_limit, lo=0.0, lo_open=True),
            "start_pose": None if self.start_pose is None else check_pose(self.start_pose, "start_pose"),
            "random_start": bool(self.random_start),
        }
        for key, value in normal.items():
            object.__setattr__(self, key, value)
        if self.max_speed is not None and self.speed_range != _DEFAULT_SPEED_RANGE:
            raise SupsafeError(f"speed_range is (0, max_speed) when max_speed is given; got speed_range="
                               f"{self.speed_range} with max_speed={self.max_speed}")

    @property
    def chooses_speed(self) -> bool:
        """Whether the action has a speed entry (``max_speed`` or ``speed_action``)."""
        return self.max_speed is not None or self.speed_action

    @property
    def action_speed_range(self) -> tuple:
        """[m/s] the speed entry's −1 and +1 map to: (0, max_speed), else ``speed_range``."""
        return (0.0, self.max_speed) if self.max_speed is not None else self.speed_range

    @property
    def observed_speed(self) -> bool:
        """Whether the observation ends with the car's speed / max_speed (with ``max_speed`` only)."""
        return self.max_speed is not None

    @property
    def observation_size(self) -> int:
        return self.beams + int(self.observed_speed)

    def sim_settings(self) -> SimSettings:
        """The simulator's settings: ``settings`` as given, else made from the simulator options."""
        if self.settings is None:
            return SimSettings(integrator=self.integrator, vehicle=self.vehicle, lidar_noise=self.lidar_noise,
                               collision=self.collision, footprint_margin=self.footprint_margin,
                               gym_compat=self.gym_compat, num_threads=self.num_threads)
        if not isinstance(self.settings, SimSettings):
            raise SupsafeError(
                f"settings must be a supsafe.sim.simulator.SimSettings, got {type(self.settings).__name__}")
        return self.settings

    @property
    def period(self) -> float:
        """Seconds per env step."""
        return self.substeps * self.sim_settings().dt

    def with_(self, **changes) -> EnvOptions:
        return replace(self, **changes)

    @classmethod
    def of(cls, options: EnvOptions | None = None, **fields) -> EnvOptions:
        """``options`` with ``fields`` changed (the defaults when ``options`` is None): what an
        environment's constructor does with its ``options=`` and keyword arguments."""
        if options is None:
            return cls(**fields)
        if not isinstance(options, EnvOptions):
            raise SupsafeError(f"options must be a supsafe.sim.env_options.EnvOptions, got {type(options).__name__}")
        return replace(options, **fields) if fields else options


_DEFAULT_SPEED_RANGE = (0.5, 4.0)


def speed_options(max_speed: float | None = None, speed: float | None = None) -> dict:
    """An environment's speed keywords: ``max_speed`` (the agent chooses its speed) when given, else the
    constant ``speed`` when given, else none (the default 2 m/s)."""
    if max_speed is not None:
        return {"max_speed": max_speed}
    return {} if speed is None else {"speed": float(speed)}


def speed_of_action(value: float, speed_range: tuple) -> float:
    """The speed [m/s] of an action's speed entry: ``value`` clipped to [-1, 1], mapped linearly so
    that −1 is ``speed_range[0]`` and +1 is ``speed_range[1]``; NaN stays NaN (the supervisor then
    reports invalid input)."""
    v = float(value)
    if math.isnan(v):
        return math.nan
    v = 1.0 if v > 1.0 else -1.0 if v < -1.0 else v
    lo, hi = speed_range
    return lo + 0.5 * (v + 1.0) * (hi - lo)


def action_of_speed(speed: float, speed_range: tuple) -> float:
    """The inverse of :func:`speed_of_action` (not clipped): a speed [m/s] as an action entry."""
    lo, hi = speed_range
    return 2.0 * (float(speed) - lo) / (hi - lo) - 1.0


def _speed_range(value: Any) -> tuple:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SupsafeError(f"speed_range must be two numbers (low, high) m/s, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SupsafeError(f"speed_range must be finite with low < high, got {value!r}")
    return (lo, hi)
