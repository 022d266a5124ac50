"""The options of supsafe's environments, in one validated dataclass that :class:`~supsafe.sim.env.F1TenthEnv`,
:class:`~supsafe.sim.vector_env.F1TenthVectorEnv` and :class:`~supsafe.sim.reality.RealityEnv` all take
(``F1TenthEnv(options=EnvOptions(...))``, or the same fields as keywords).

The defaults are the paper's setup: 20 beams scaled by 10 m, ±0.4 rad steering at a constant 2 m/s,
10 physics steps per env step, a 100 s time limit. Every bad value raises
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

__all__ = ["EnvOptions"]


@dataclass(frozen=True)
class EnvOptions:
    """How an environment observes, acts and simulates (see the module docstring)."""

    beams: int = 20                      #: observed beams, evenly spaced over the scan pattern
    range_scale: float = 10.0            #: observation = range / range_scale, clipped to [0, 1] [m]
    max_steer: float = 0.4               #: steering of action +1 [rad]
    speed: float = 2.0                   #: constant driving speed [m/s]
    speed_action: bool = False           #: a second action entry in [-1, 1] maps linearly onto speed_range
    speed_range: tuple = (0.5, 4.0)      #: [m/s], with speed_action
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
            "substeps": int_in_range("substeps", self.substeps, 1),
            "time_limit": None if self.time_limit is None
            else float_in_range("time_limit", self.time_limit, lo=0.0, lo_open=True),
            "start_pose": None if self.start_pose is None else check_pose(self.start_pose, "start_pose"),
            "random_start": bool(self.random_start),
        }
        for key, value in normal.items():
            object.__setattr__(self, key, value)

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


def _speed_range(value: Any) -> tuple:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SupsafeError(f"speed_range must be two numbers (low, high) m/s, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SupsafeError(f"speed_range must be finite with low < high, got {value!r}")
    return (lo, hi)
