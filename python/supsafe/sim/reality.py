"""The "reality" simulator profile: a car that differs from the nominal simulator the way a real
F1Tenth car on a lab floor does, so the real-car study can be reproduced without a car.

:class:`RealityEnv` is a :class:`~supsafe.sim.env.F1TenthEnv` (same observation, action, info and
extra methods, so the evaluation and the wrappers run on it unchanged) whose physics step adds, by
composition over the C++ simulator:

- **lower and varying friction**: the track is cut into ``friction_zones`` stretches along the
  centerline, each with its own μ drawn from ``mu_range`` (around the 0.523 the authors' own car
  model assumed); the car's mass and maximum acceleration are the authors' car values (3.47 kg,
  8.5 m/s²). One simulator per zone; the car moves between them with its full state;
- **extra steering delay** (``extra_steer_delay_steps`` physics steps on top of the nominal FIFO)
  and a **servo offset** (a constant steering trim error) — neither known to the supervisor;
- **speed-controller lag**: the speed set-point reaching the motor controller follows the command
  through a first-order lag of time constant ``speed_lag_s``;
- **LiDAR noise and dropouts**: Gaussian range noise, and each beam lost (no echo: ``inf``) with
  probability ``lidar_dropout``; the observation goes through the same scan conversion as the ROS
  node (:func:`supsafe.online.messages.ranges_to_observation`, which fills a dropout from its
  neighbours);
- **localisation noise and latency**: :meth:`RealityEnv.odometry` reports the pose
  ``pose_latency_s`` old, with Gaussian noise on x, y, yaw and on the twist;
- **control-period jitter**: a planner step holds its command for a period drawn around the
  nominal one (σ ``period_jitter_s``, whole physics steps); the real-time driver jitters its tick
  times the same way.

:meth:`RealityProfile.nominal` switches every gap off: the env then steps exactly like
``F1TenthEnv`` (a test checks it bit for bit). Beyond ``F1TenthEnv``: :meth:`RealityEnv.hold`,
:meth:`RealityEnv.advance` (wall-clock stepping for the real-time driver), :meth:`RealityEnv.laser_scan`
and :meth:`RealityEnv.odometry` (what the sensors would publish), :meth:`RealityEnv.zone_mu`.
"""

from __future__ import annotations

import collections
import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from ..errors import SupsafeError
from ..validation import finite_float, float_in_range, non_negative_int, positive_int
from .env import F1TenthEnv
from .simulator import INFO_INDEX, SimSettings, make_simulator

__all__ = ["RealityProfile", "RealityEnv", "CAR_MODEL"]

#: The authors' more conservative model of their real car (mu, m, a_max; max steer 0.4 rad).
CAR_MODEL = {"mu": 0.523, "m": 3.47, "a_max": 8.5}


@dataclass(frozen=True)
class RealityProfile:
    """How the emulated car differs from the nominal simulator (SI units)."""

    mu_range: tuple = (0.45, 0.62)
    """Friction of each floor zone, drawn uniformly from this range."""
    friction_zones: int = 8
    """Stretches of equal length along the centerline, each with its own friction."""
    mass: float = CAR_MODEL["m"]
    a_max: float = CAR_MODEL["a_max"]
    extra_steer_delay_steps: int = 2
    """Physics steps (0.01 s) of steering delay beyond the nominal FIFO (2)."""
    servo_offset: float = 0.015
    """Constant steering trim error added to every command [rad]."""
    speed_lag_s: float = 0.15
    """Time constant of the first-order lag of the speed set-point [s] (0: none)."""
    lidar_noise: float = 0.02
    """σ of the Gaussian range noise [m]."""
    lidar_dropout: float = 0.03
    """Probability that a beam returns no echo."""
    pose_noise_xy: float = 0.02
    """σ of the localisation noise on x and y [m]."""
    pose_noise_yaw: float = 0.01
    """σ of the localisation noise on yaw [rad]."""
    twist_noise: float = 0.05
    """σ of the noise on the odometry's speed [m/s] (and 0.05 rad/s × this on the yaw rate per m/s)."""
    pose_latency_s: float = 0.05
    """Age of the pose when it is published (a particle filter) [s]."""
    period_jitter_s: float = 0.005
    """σ of the control period [s]."""
    seed: int = 0
    """Seed of the friction zones (the floor) and of every noise stream."""

    def validate(self) -> RealityProfile:
        try:
            lo, hi = (float(v) for v in self.mu_range)
        except (TypeError, ValueError):
            raise SupsafeError(f"RealityProfile.mu_range must be two numbers, got {self.mu_range!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise SupsafeError(f"RealityProfile.mu_range must satisfy 0 < low <= high, got {self.mu_range!r}")
        for name in ("mass", "a_max"):
            float_in_range(f"RealityProfile.{name}", getattr(self, name), lo=0.0, lo_open=True)
        finite_float("RealityProfile.servo_offset", self.servo_offset)
        for name in ("speed_lag_s", "lidar_noise", "pose_noise_xy", "pose_noise_yaw", "twist_noise",
                     "pose_latency_s", "period_jitter_s"):
            float_in_range(f"RealityProfile.{name}", getattr(self, name), lo=0.0)
        if not 0.0 <= self.lidar_dropout < 1.0:
            raise SupsafeError(f"RealityProfile.lidar_dropout must be in [0, 1), got {self.lidar_dropout!r}")
        positive_int("RealityProfile.friction_zones", self.friction_zones)
        for name in ("extra_steer_delay_steps", "seed"):
            non_negative_int(f"RealityProfile.{name}", getattr(self, name))
        if self.pose_latency_s > 1.0:
            raise SupsafeError(f"RealityProfile.pose_latency_s must be at most 1 s, got {self.pose_latency_s}")
        return self

    @classmethod
    def nominal(cls, **overrides) -> RealityProfile:
        """Every gap off: the nominal simulator's car (f1tenth_gym's parameters)."""
        values: dict[str, Any] = dict(
            mu_range=(1.0489, 1.0489), friction_zones=1, mass=3.74, a_max=9.51, extra_steer_delay_steps=0,
            servo_offset=0.0, speed_lag_s=0.0, lidar_noise=0.0, lidar_dropout=0.0, pose_noise_xy=0.0,
            pose_noise_yaw=0.0, twist_noise=0.0, pose_latency_s=0.0, period_jitter_s=0.0)
        values.update(overrides)
        return cls(**values)

    def with_(self, **changes) -> RealityProfile:
        return replace(self, **changes)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mu_range"] = list(self.mu_range)
        return d


class RealityEnv(F1TenthEnv):
    """:class:`~supsafe.sim.env.F1TenthEnv` with the reality gaps of ``profile`` (see the module
    docstring). Every other keyword is the base env's (``settings`` must not be given: the profile
    makes them)."""

    def __init__(self, map: Any = None, *, profile: RealityProfile | None = None, scan_window: int = 2,
                 **kwargs) -> None:
        if "settings" in kwargs:
            raise SupsafeError("RealityEnv makes its own simulator settings from the profile; do not pass settings")
        self.profile = prof = (profile or RealityProfile()).validate()
        for k in ("vehicle", "lidar_noise"):
            if k in kwargs:
                raise SupsafeError(f"RealityEnv: {k} comes from the profile (RealityProfile)")
        base = SimSettings(
            integrator=kwargs.pop("integrator", "RK4"), collision=kwargs.pop("collision", "footprint"),
            footprint_margin=kwargs.pop("footprint_margin", 0.0),
            steer_delay_steps=2 + int(prof.extra_steer_delay_steps), lidar_noise=float(prof.lidar_noise),
        )
        floor = np.random.default_rng(np.random.SeedSequence([int(prof.seed), 0xF100]))
        lo, hi = (float(v) for v in prof.mu_range)
        self._zone_mu = tuple(float(v) for v in floor.uniform(lo, hi, int(prof.friction_zones)))
        self._settings_of = [base.with_(vehicle={"mu": mu, "m": float(prof.mass), "a_max": float(prof.a_max)})
                             for mu in self._zone_mu]
        super().__init__(map, settings=self._settings_of[0], **kwargs)
        if self.options.max_speed is not None:
            raise SupsafeError("RealityEnv: max_speed (the speed in the observation) is F1TenthEnv's only for now")
        self.scan_window = int(scan_window)
        # One simulator per zone (the first is the base env's); the car moves between them.
        self._sims = [self._sim] + [make_simulator(self.track_map, s, 1, 0) for s in self._settings_of[1:]]
        self._zone = 0
        self._lap_length = self._sim.centerline_length  # the track map's centerline (the base env requires one)
        self._zone_len = self._lap_length / len(self._sims)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(prof.seed), 0x5E45]))
        self._alpha = 1.0 if prof.speed_lag_s <= 0 else 1.0 - math.exp(-self.settings.dt / prof.speed_lag_s)
        self._steer_cmd = 0.0
        self._speed_cmd = 0.0
        self._speed_setpoint = 0.0
        self._clock = 0.0  # seconds since construction (monotonic across resets: sensor stamps)
        keep = int(math.ceil(max(prof.pose_latency_s, 0.0) / self.settings.dt)) + 2
        self._history: collections.deque = collections.deque(maxlen=keep)
        self._one = np.zeros((1, 2))
        # Beams an observation reads: each observed beam and its window (for dropout repair).
        n = self.settings.num_beams
        w = np.arange(-self.scan_window, self.scan_window + 1)
        self._window_beams = np.unique(np.clip(self.beam_indices[:, None] + w[None, :], 0, n - 1)).astype(np.int32)
        self._sparse = np.full(n, np.nan)

    # ---- friction zones ----------------------------------------------------------------------
    @property
    def zone_mu(self) -> tuple:
        """Friction of each zone, in driving order from the centerline's start."""
        return self._zone_mu

    @property
    def zone(self) -> int:
        return self._zone

    def _zone_of(self, s: float) -> int:
        return min(int((s % self._lap_length) / self._zone_len), len(self._sims) - 1)

    def _enter_zone(self, z: int) -> None:
        if z == self._zone:
            return
        old, new = self._sim, self._sims[z]
        new.set_state(0, old.state(0), old.pending_steer(0))
        new.set_status(0, old.status(0))
        new.set_rng_state(0, old.rng_state(0))
        self._sim = new
        self._zone = z

    # ---- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([int(self.profile.seed), 0x5E45, int(seed)]))
        obs, info = super().reset(seed=seed, options=options)
        self._enter_zone(self._zone_of(self._sim.status(0).s))
        v = float(self._sim.state(0)[3])
        self._speed_setpoint = self._speed_cmd = v  # a car reset at speed is already driving at it
        self._steer_cmd = float(self._sim.state(0)[2])
        self._history.clear()
        self._record()
        obs = self._observe()
        return obs, info

    # ---- the car -----------------------------------------------------------------------------
    def hold(self, steer: float, speed: float) -> None:
        """The command the car executes from now on (the servo offset and the speed lag apply)."""
        steer, speed = float(steer), float(speed)
        if not (math.isfinite(steer) and math.isfinite(speed)):
            raise SupsafeError(f"command must be finite, got steer={steer!r}, speed={speed!r}")
        self._steer_cmd = min(max(steer, -self.max_steer), self.max_steer)
        self._speed_cmd = speed

    def advance(self, seconds: float) -> int:
        """Run the physics for ``seconds`` (whole physics steps, at least one when > 0) holding the
        current command; returns the steps run. For the real-time driver."""
        if self._needs_reset:
            raise SupsafeError("call reset() before advance()")
        n = int(round(float(seconds) / self.settings.dt))
        self._physics(n)
        return n

    def _physics(self, n: int) -> None:
        self._enter_zone(self._zone_of(self._sim.status(0).s))
        act = self._one
        act[0, 0] = self._steer_cmd + self.profile.servo_offset
        a = self._alpha
        dt = self.settings.dt
        for _ in range(n):
            self._speed_setpoint += a * (self._speed_cmd - self._speed_setpoint)
            act[0, 1] = self._speed_setpoint
            self._sim.step(act, 1)
            self._clock += dt
            self._record()

    def _record(self) -> None:
        if self._history.maxlen:
            self._history.append((self._clock, self._sim.state(0)))

    def _period_steps(self) -> int:
        j = self.profile.period_jitter_s
        if j <= 0:
            return self.substeps
        return max(1, int(round(self.substeps + self._rng.normal(0.0, j / self.settings.dt))))

    def _advance(self, steer: float, speed: float):
        if self._needs_reset:
            raise SupsafeError("call reset() before step()")
        prev_progress = self._info[0, INFO_INDEX["progress"]]
        self._steer_cmd = float(steer)  # step()/step_command() already clipped it
        self._speed_cmd = float(speed)
        self._physics(self._period_steps())
        obs = self._observe()
        self._sim.info_into(self._info)
        return self._finish_step(obs, prev_progress)

    # ---- sensors -----------------------------------------------------------------------------
    def _dropouts(self, r: np.ndarray) -> np.ndarray:
        p = self.profile.lidar_dropout
        if p > 0:
            r[self._rng.random(r.shape[0]) < p] = np.inf
        return r

    def _observe(self) -> np.ndarray:
        from ..online.messages import ranges_to_observation

        r = self._dropouts(self._sim.scan_beams(0, self._window_beams))
        sparse = self._sparse
        sparse[self._window_beams] = r
        obs = ranges_to_observation(sparse, self.beam_indices, self.range_scale, self.scan_window, 0.0,
                                    self.settings.max_range)
        self._obs[0] = obs
        return obs.copy()

    def observation(self) -> np.ndarray:
        return self._observe()

    @property
    def time(self) -> float:
        """The sensors' clock: seconds of physics run since construction (never goes back)."""
        return self._clock

    def laser_scan(self) -> dict:
        """The full scan now, as the LiDAR driver would publish it: ``ranges`` (noise, dropouts as
        inf), ``angle_min``, ``angle_increment``, ``range_min``, ``range_max``, ``stamp``."""
        n, fov = self.settings.num_beams, self.settings.fov
        return {
            "ranges": self._dropouts(self._sim.scan(0)),
            "angle_min": -fov / 2.0,
            "angle_increment": fov / (n - 1) if n > 1 else 0.0,
            "range_min": 0.0,
            "range_max": float(self.settings.max_range),
            "stamp": self._clock,
        }

    def odometry(self) -> dict:
        """The localisation's latest output: the pose ``pose_latency_s`` ago with noise, and the
        twist (body-frame ``vx``, ``vy`` and ``yaw_rate``, noisy), with its ``stamp``."""
        prof = self.profile
        target = self._clock - prof.pose_latency_s
        stamp, s = self._history[0] if self._history else (self._clock, self._sim.state(0))
        for t, state in self._history:
            if t > target + 1e-9:
                break
            stamp, s = t, state
        g = self._rng
        x = s[0] + g.normal(0.0, prof.pose_noise_xy) if prof.pose_noise_xy else s[0]
        y = s[1] + g.normal(0.0, prof.pose_noise_xy) if prof.pose_noise_xy else s[1]
        yaw = s[4] + g.normal(0.0, prof.pose_noise_yaw) if prof.pose_noise_yaw else s[4]
        v = s[3] + (g.normal(0.0, prof.twist_noise) if prof.twist_noise else 0.0)
        r = s[5] + (g.normal(0.0, 0.05 * prof.twist_noise * max(abs(s[3]), 1.0)) if prof.twist_noise else 0.0)
        return {"stamp": stamp, "x": float(x), "y": float(y), "yaw": float(math.atan2(math.sin(yaw), math.cos(yaw))),
                "vx": float(v * math.cos(s[6])), "vy": float(v * math.sin(s[6])), "yaw_rate": float(r)}

    # ---- snapshots ---------------------------------------------------------------------------
    def get_state(self) -> dict:
        snap = super().get_state()
        snap["reality"] = {
            "zone": self._zone, "steer_cmd": self._steer_cmd, "speed_cmd": self._speed_cmd,
            "speed_setpoint": self._speed_setpoint, "clock": self._clock, "rng": self._rng.bit_generator.state,
            "history": [(t, s.tolist()) for t, s in self._history],
        }
        return snap

    def set_state(self, snapshot: dict) -> None:
        try:
            r = snapshot["reality"]
            z = int(r["zone"])
            if not 0 <= z < len(self._sims):
                raise ValueError(f"zone {z} out of range")
        except (KeyError, TypeError, ValueError) as exc:
            raise SupsafeError(f"not a RealityEnv snapshot: {exc}") from None
        self._sim = self._sims[z]
        self._zone = z
        super().set_state(snapshot)
        self._steer_cmd, self._speed_cmd = float(r["steer_cmd"]), float(r["speed_cmd"])
        self._speed_setpoint, self._clock = float(r["speed_setpoint"]), float(r["clock"])
        self._rng.bit_generator.state = r["rng"]
        self._history.clear()
        for t, s in r["history"]:
            self._history.append((float(t), np.asarray(s, dtype=np.float64)))
