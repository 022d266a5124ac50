"""The simulator from Python: validated settings, construction, start poses, and f1tenth_gym-style replay.

The C++ :class:`supsafe._core.Simulator` steps N cars in one call (vehicle + actuators, collision,
LiDAR on request, progress and laps along the centerline). This module is what the environments,
the ``supsafe sim`` CLI, the benchmarks and the parity tests share, so they all run the same code:

- :class:`SimSettings` — every option, checked once, turned into a :class:`SimulatorConfig`.
- :func:`make_simulator` — a simulator for a :class:`~supsafe.track.maps.TrackMap`.
- :func:`observation_beams` — the beam indices an observation takes from the full scan pattern.
- :func:`start_pose` — a fixed or random start along the centerline, drawn from a numpy Generator.
- :func:`replay` — open-loop replay of per-step (steer, speed) commands, f1tenth_gym's protocol
  with ``gym_compat`` (its reset's zero-action step, its zero-filled steering FIFO, its TTC rule
  and what it does to a car in collision, its quantised beam angles).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import _core
from .._core import CollisionRule, LidarParams, Simulator, SimulatorConfig, VehicleParams
from ..errors import SupsafeError
from ..track.maps import missing_centerline_hint
from ..validation import float_in_range, int_in_range
from .vehicle import commands_array, integrator_from_name, params_from_dict, state_at_rest

__all__ = [
    "COLLISION_RULES",
    "GYM_ANGLE_TABLE",
    "INFO_COLUMNS",
    "INFO_INDEX",
    "ReplayResult",
    "SimSettings",
    "collision_rule",
    "make_simulator",
    "observation_beams",
    "replay",
    "start_pose",
]

#: f1tenth_gym's beam-angle table size (ScanSimulator2D's theta_dis).
GYM_ANGLE_TABLE = 2000

#: The columns of :meth:`Simulator.info_into`'s rows, one row per car.
INFO_COLUMNS = ("x", "y", "steer", "speed", "yaw", "yaw_rate", "slip", "collision", "collided", "time",
                "s", "lateral", "progress", "laps", "last_lap_time", "steps")
#: Column name -> its index in an info row.
INFO_INDEX = {name: k for k, name in enumerate(INFO_COLUMNS)}

#: Names accepted for the collision rule.
COLLISION_RULES = {"footprint": CollisionRule.Footprint, "ttc": CollisionRule.TTC, "off": CollisionRule.Off}


def collision_rule(rule: Any) -> CollisionRule:
    """:class:`CollisionRule` from a member or a case-insensitive name (footprint, ttc, off)."""
    if isinstance(rule, CollisionRule):
        return rule
    if isinstance(rule, str) and rule.strip().lower() in COLLISION_RULES:
        return COLLISION_RULES[rule.strip().lower()]
    raise SupsafeError(f"unknown collision rule {rule!r}; expected one of {', '.join(COLLISION_RULES)}")


@dataclass(frozen=True)
class SimSettings:
    """Everything the simulator needs besides the map and the seed. Defaults: f1tenth_gym's car
    and LiDAR with the honest footprint collision and exact beam angles.

    ``gym_compat=True`` switches on f1tenth_gym's quirks together: its TTC collision rule, its
    zeroing of speed/yaw/yaw rate/slip on a collision (the car keeps being stepped), and its
    2000-entry beam-angle table.
    """

    integrator: str = "RK4"                 #: "RK4" (f1tenth_gym's default) or "Euler"
    dt: float = 0.01                        #: physics step [s]
    vehicle: Any = None                     #: VehicleParams, a mapping of overrides, or None
    steer_delay_steps: int = 2              #: steering FIFO length
    num_beams: int = 1080                   #: beams of the full scan pattern
    fov: float = 4.7                        #: field of view [rad]
    max_range: float = 30.0                 #: [m]
    lidar_noise: float = 0.0                #: σ of Gaussian range noise [m] (f1tenth_gym: 0.01)
    angle_table: int = 0                    #: 0: exact beam angles; 2000: f1tenth_gym's table
    collision: Any = "footprint"            #: "footprint", "ttc" or "off"
    footprint_margin: float = 0.0           #: grows the footprint on each side [m]
    ttc_threshold: float = 0.005            #: [s]
    zero_state_on_collision: bool = False   #: f1tenth_gym's response to a collision
    freeze_on_collision: bool = True        #: stop stepping a collided car until reset
    num_threads: int = 1                    #: threads for many cars (0: all hardware threads)
    gym_compat: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        if self.gym_compat:
            # Quirks on together; frozen dataclass, so set through object.__setattr__.
            for k, v in (("collision", "ttc"), ("zero_state_on_collision", True),
                         ("freeze_on_collision", False), ("angle_table", GYM_ANGLE_TABLE)):
                object.__setattr__(self, k, v)
        self.config()  # validate now: bad settings fail at construction, naming the field

    def vehicle_params(self) -> VehicleParams:
        if self.vehicle is None:
            return VehicleParams()
        if isinstance(self.vehicle, VehicleParams):
            p = self.vehicle
            try:
                p.validate()
            except ValueError as exc:
                raise SupsafeError(str(exc)) from None
            return p
        if isinstance(self.vehicle, Mapping):
            return params_from_dict(self.vehicle)
        raise SupsafeError(f"vehicle must be VehicleParams, a mapping or None, got {type(self.vehicle).__name__}")

    def lidar_params(self) -> LidarParams:
        try:
            return LidarParams(
                num_beams=int_in_range("num_beams", self.num_beams, 1),
                fov=float_in_range("fov", self.fov, lo=0.0, hi=2 * math.pi),
                max_range=float_in_range("max_range", self.max_range, lo=0.0, lo_open=True),
                angle_table=int_in_range("angle_table", self.angle_table, 0),
                noise_std=float_in_range("lidar_noise", self.lidar_noise, lo=0.0),
            )
        except ValueError as exc:
            raise SupsafeError(str(exc)) from None

    def config(self) -> SimulatorConfig:
        c = SimulatorConfig()
        c.vehicle = self.vehicle_params()
        c.integrator = integrator_from_name(self.integrator)
        c.dt = float_in_range("dt", self.dt, lo=0.0, lo_open=True)
        c.steer_delay_steps = int_in_range("steer_delay_steps", self.steer_delay_steps, 0, _core.MAX_STEER_DELAY)
        c.lidar = self.lidar_params()
        c.collision = collision_rule(self.collision)
        c.footprint_margin = float_in_range("footprint_margin", self.footprint_margin)
        c.ttc_threshold = float_in_range("ttc_threshold", self.ttc_threshold, lo=0.0, lo_open=True)
        c.zero_state_on_collision = bool(self.zero_state_on_collision)
        c.freeze_on_collision = bool(self.freeze_on_collision)
        c.num_threads = int_in_range("num_threads", self.num_threads, 0, 256)
        try:
            c.validate()
        except ValueError as exc:
            raise SupsafeError(str(exc)) from None
        return c

    def with_(self, **changes) -> SimSettings:
        return replace(self, **changes)


def make_simulator(track_map, settings: SimSettings | None = None, num_cars: int = 1, seed: int = 0) -> Simulator:
    """A :class:`Simulator` of ``num_cars`` cars on ``track_map`` (its centerline, when it has one,
    drives progress and lap counting)."""
    settings = settings or SimSettings()
    num_cars = int_in_range("num_cars", num_cars, 1)
    try:
        return Simulator(track_map.grid, track_map.centerline, settings.config(), num_cars, int(seed) % 2**64)
    except ValueError as exc:
        raise SupsafeError(str(exc)) from None


def observation_beams(n: int, num_beams: int = 1080) -> np.ndarray:
    """Indices of ``n`` beams evenly spaced over the full pattern, both ends included (int32)."""
    n = int_in_range("beams", n, 1, num_beams)
    if n == 1:
        return np.array([num_beams // 2], dtype=np.int32)
    return np.round(np.linspace(0, num_beams - 1, n)).astype(np.int32)


def start_pose(track_map, rng: np.random.Generator | None = None, random: bool = False) -> tuple:
    """(x, y, yaw): the centerline's first point facing along it, or with ``random`` a point at an
    arc length drawn uniformly from ``rng``, facing along the centerline."""
    cl = track_map.centerline
    if cl is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: no start pose along it; "
                           + missing_centerline_hint(getattr(track_map, "yaml_path", track_map.name)))
    if not random:
        return track_map.start_pose
    if rng is None:
        raise SupsafeError("a random start pose needs a numpy Generator")
    s = float(rng.uniform(0.0, cl.length))
    x, y = cl.point_at(s)
    return float(x), float(y), float(cl.heading_at(s))


# ---------------------------------------------------------------------------------------------
# replay


@dataclass
class ReplayResult:
    """States after each physics step, collision flags, and the scans asked for."""

    states: np.ndarray                 #: (N, 7) [x, y, steer, speed, yaw, yaw_rate, slip]
    collision: np.ndarray              #: (N,) bool, the step's collision flag
    scans: np.ndarray | None = None  #: (K, num_beams) full scans, noise included
    scan_step: np.ndarray | None = None  #: (K,) index of the step each scan was taken after


def replay(
    track_map,
    actions: Any,
    pose: Any,
    *,
    integrator: str = "RK4",
    gym_compat: bool = False,
    settings: SimSettings | None = None,
    scans_every: int = 0,
    seed: int = 0,
) -> ReplayResult:
    """Apply one (steer, speed) row of ``actions`` per physics step from ``pose`` (x, y, yaw) at rest
    with an empty (zero) steering FIFO, and record the state after every step: the protocol of
    :func:`supsafe.sim.vehicle.replay` (which replays the vehicle model alone, with recorded
    collisions) in the full simulator, which detects collisions and takes scans.

    ``gym_compat`` reproduces f1tenth_gym (f110_gym 0.2.1): its ``reset()`` runs one zero-action step
    first, collisions use its TTC rule and zero speed, yaw, yaw rate and slip, beams use its angle
    table. Otherwise the footprint rule applies and a collided car stops. ``scans_every=K`` (> 0)
    keeps the full scan taken after steps 0, K, 2K, ... (the scan the collision test saw).
    """
    a = commands_array(actions)
    start_state = state_at_rest(pose)
    scans_every = int_in_range("scans_every", scans_every, 0)
    settings = (settings or SimSettings()).with_(integrator=integrator, gym_compat=gym_compat)
    sim = make_simulator(track_map, settings, 1, seed)
    sim.reset(0, start_state)
    if gym_compat:
        sim.step(np.zeros((1, 2)))  # f1tenth_gym's reset() steps once with a zero action
    n = a.shape[0]
    states = np.empty((n, 7))
    collision = np.zeros(n, dtype=bool)
    scan_steps = np.arange(0, n, scans_every) if scans_every else np.zeros(0, dtype=np.int64)
    scans = np.empty((len(scan_steps), sim.num_beams))  # no rows without scans_every
    q = 0
    for k in range(n):
        take = scans_every > 0 and k % scans_every == 0
        sim.step(a[k], 1, take)
        states[k] = sim.state(0)
        collision[k] = sim.status(0).collision
        if take:
            scans[q] = sim.last_scan(0)
            q += 1
    return ReplayResult(states, collision, scans if scans_every else None, scan_steps if scans_every else None)
