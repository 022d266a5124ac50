"""``supsafe/F1Tenth-v0``: the paper's F1Tenth setup as a gymnasium environment over the C++ simulator.

Defaults are the paper's: the observation is 20 beams evenly spaced over the 4.7 rad field of view
of the 1080-beam LiDAR, range / 10 m clipped to [0, 1] (float32); the action is the steering in
[-1, 1] scaled to ±0.4 rad at a constant 2 m/s; one env step holds the action for 10 physics steps
of 0.01 s (planner at 10 Hz). ``terminated`` on a collision (the car's footprint against the map
by default), ``truncated`` when the time limit is reached. Only the observed beams are ray-marched
at the planner rate.

Choosing the speed is opt-in: ``max_speed=V`` (an :class:`~supsafe.sim.env_options.EnvOptions` field,
so also ``gymnasium.make("supsafe/F1Tenth-v0", max_speed=V)``) makes the action (steer, speed) in
[-1, 1]²: steering ``a[0]·max_steer`` rad, speed ``(a[1] + 1) / 2 · V`` m/s (−1 brakes to a stop, +1
is V); the observation then has one more entry, the car's measured speed / V clipped to [0, 1], last.

Actions outside the action space are clipped into it (gymnasium's ``Box`` bounds); a NaN or
infinite action raises :class:`~supsafe.errors.SupsafeError`, as do an unknown map (the message
lists the shipped maps), a map without a centerline and a start pose whose footprint touches a wall.

The reward is the progress along the centerline this step as a fraction of a lap (−1 on a
collision); supsafe's training wraps the env for its own rewards (:mod:`supsafe.sim.wrappers`).

``info``: ``pose`` (x, y, yaw), ``speed``, ``steer`` (the actual steering angle), ``progress``
(metres driven along the centerline since the reset, unwrapped), ``s`` (arc length of the car's
projection), ``laps`` (completed laps), ``lap_times`` (their durations), ``lap_time`` (latest or
None), ``collision``, ``time`` (simulated seconds since the reset).

Beyond the gymnasium API, for the supervisor, the hardware loop and checkpoints: :meth:`vehicle_state`,
:meth:`pending_steer`, :meth:`step_command` (an explicit steering/speed command; ``step()`` takes one as a
:class:`~supsafe.sim.drive_command.DriveCommand`, so that it passes through wrappers),
:meth:`set_vehicle_state` (continue from a measured state without a reset), :meth:`get_state` /
:meth:`set_state` (snapshot / restore), and :meth:`attach_kernel` (draw a viability kernel slice).
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import SupsafeError
from ..track.maps import DEFAULT_MAP, TrackMap, load_map, missing_centerline_hint
from .drive_command import DriveCommand
from .env_options import EnvOptions, speed_of_action
from .render import display_available
from .simulator import INFO_COLUMNS, INFO_INDEX, make_simulator, observation_beams
from .start_state import RESET_OPTIONS, reset_state

__all__ = ["F1TenthEnv", "load_track"]

def load_track(map: Any = None, track_map: TrackMap | None = None) -> TrackMap:
    """The :class:`TrackMap` an environment drives on: ``track_map`` as given, else ``map`` (a
    shipped map's name or a map_server yaml path; default :data:`supsafe.track.maps.DEFAULT_MAP`),
    which must have a centerline."""
    if track_map is not None:
        if map is not None:
            raise SupsafeError("give either map or track_map, not both")
        if not isinstance(track_map, TrackMap):
            raise SupsafeError(f"track_map must be a supsafe.track.maps.TrackMap, got {type(track_map).__name__}")
        tm = track_map
    else:
        if map is None:
            map = DEFAULT_MAP
        if not isinstance(map, (str, os.PathLike)):
            raise SupsafeError(f"map must be a shipped map's name or a yaml path, got {type(map).__name__}")
        tm = load_map(map)
    if tm.centerline is None:
        raise SupsafeError(
            f"{tm.yaml_path}: map '{tm.name}' has no centerline ({tm.yaml_path.stem}_centerline.csv with "
            "x, y, w_right, w_left per line): progress, laps and start poses need one; "
            + missing_centerline_hint(tm.yaml_path)
        )
    return tm


class F1TenthEnv(gym.Env):
    """F1Tenth car on a track map (see the module docstring).

    map / track_map: shipped map name or yaml path (default ``supsafe.track.maps.DEFAULT_MAP``), or a loaded
        :class:`~supsafe.track.maps.TrackMap`.
    render_mode: "rgb_array" or "human".
    options: an :class:`~supsafe.sim.env_options.EnvOptions` (observation, action, start, simulator);
        its fields may also be given as keywords (``F1TenthEnv("lab17", beams=10)``), which change
        ``options`` when both are given.
    """

    # "human" only where a display exists, so gymnasium's checker (which tries every mode) and
    # users on a headless machine get a clear answer instead of a failing window.
    metadata = {"render_modes": ["rgb_array", "human"] if display_available() else ["rgb_array"],
                "render_fps": 10}

    def __init__(
        self,
        map: Any = None,
        *,
        track_map: TrackMap | None = None,
        render_mode: str | None = None,
        options: EnvOptions | None = None,
        **option_fields: Any,
    ) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            why = " (no display here for 'human')" if render_mode == "human" else ""
            raise SupsafeError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}{why}"
            )
        self.render_mode = render_mode
        self.track_map = load_track(map, track_map)
        self.options = o = EnvOptions.of(options, **option_fields)
        self.settings = settings = o.sim_settings()
        self.max_steer, self.speed, self.substeps = o.max_steer, o.speed, o.substeps
        self.period = o.period  #: seconds per env step
        self.range_scale = o.range_scale
        # speed_action: the action has a speed entry (max_speed or the older speed_action=True);
        # speed_range: what its -1 and +1 are [m/s]
        self.speed_action, self.speed_range = o.chooses_speed, o.action_speed_range
        self.max_speed = o.max_speed  #: top of the agent's speed [m/s], None: constant speed (and none observed)
        self.time_limit = o.time_limit
        self.beam_indices = observation_beams(o.beams, settings.num_beams)
        self.random_start = o.random_start
        self.start_pose = o.start_pose

        self.observation_space = spaces.Box(0.0, 1.0, shape=(o.observation_size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2 if self.speed_action else 1,), dtype=np.float32)

        self._sim = make_simulator(self.track_map, settings, 1, 0)
        self._act = np.zeros((1, 2))
        self._obs = np.zeros((1, o.beams), dtype=np.float32)
        self._info = np.zeros((1, len(INFO_COLUMNS)))
        self._lap_times: list = []
        self._laps = 0
        self._noise_seeded = False
        self._needs_reset = True
        self._kernel = None
        self._renderer = None
        self._trajectory: list = []

    # ---- gymnasium API ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """New episode. ``options``: ``pose`` (x, y, yaw), ``speed`` (initial m/s), ``random``
        (bool, overrides random_start), or ``state`` (a full 7-D state) with optional ``pending``
        (the steering FIFO, next applied first)."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise SupsafeError(f"unknown reset option(s) {unknown}; known: {', '.join(RESET_OPTIONS)}")
        if seed is not None or not self._noise_seeded:
            self._sim.seed(0, int(self.np_random.integers(0, 2**63)))
            self._noise_seeded = True
        state = reset_state(self.track_map, self._sim, self.np_random, options, self.start_pose, self.random_start)
        self._sim.reset(0, state, options.get("pending"))
        self._lap_times = []
        self._laps = 0
        self._needs_reset = False
        self._sim.observe(self.beam_indices, self.range_scale, True, self._obs)
        self._sim.info_into(self._info)
        self._trajectory = [(state[0], state[1])]
        if self.render_mode == "human":
            self.render()
        return self._observed(self._obs[0]), self._make_info(self._info[0])

    def step(self, action):
        """Hold ``action`` for ``substeps`` physics steps. Out-of-space actions are clipped. A
        :class:`~supsafe.sim.drive_command.DriveCommand` is applied as :meth:`step_command` applies it."""
        if isinstance(action, DriveCommand):
            return self.step_command(action.steer, action.speed)
        steer, speed = self._command(action)
        return self._advance(steer, speed)

    def step_command(self, steer: float, speed: float):
        """One env step with an explicit command: steering [rad] (clipped to ±max_steer) and speed
        [m/s] (as given: the supervisor's stop is speed 0)."""
        steer, speed = float(steer), float(speed)
        if not (math.isfinite(steer) and math.isfinite(speed)):
            raise SupsafeError(f"command must be finite, got steer={steer!r}, speed={speed!r}")
        return self._advance(min(max(steer, -self.max_steer), self.max_steer), speed)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; set render_mode='rgb_array' or 'human'")
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.track_map, human=self.render_mode == "human")
        state = self.vehicle_state()
        scan = self._sim.scan_beams(0, self.beam_indices)
        angles = self._sim_beam_angles()[self.beam_indices]
        frame = self._renderer.draw(state, self.settings.vehicle_params(), scan, angles, self._trajectory,
                                    kernel=self._kernel)
        if self.render_mode == "human":
            self._renderer.show(frame, 1.0 / self.metadata["render_fps"])
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- beyond gymnasium -------------------------------------------------------------------

    @property
    def simulator(self):
        """The underlying :class:`supsafe._core.Simulator` (one car)."""
        return self._sim

    def vehicle_state(self) -> np.ndarray:
        """The true 7-D state [x, y, steer, speed, yaw, yaw_rate, slip]."""
        return self._sim.state(0)

    def pending_steer(self) -> np.ndarray:
        """Steering commands still in the actuator FIFO, the next one to be applied first [rad]."""
        return self._sim.pending_steer(0)

    def set_vehicle_state(self, state: Any, pending: Any = None) -> None:
        """Overwrite the state (and FIFO) without a reset: time, laps and progress continue, the move
        counts as driving (for a hardware loop feeding back the measured state)."""
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if s.shape != (7,) or not np.isfinite(s).all():
            raise SupsafeError(
                f"state must be 7 finite numbers [x, y, steer, speed, yaw, yaw_rate, slip], got {state!r}")
        self._sim.set_state(0, s, self.pending_steer() if pending is None else pending)

    def observation(self) -> np.ndarray:
        """The observation at the current state (no step)."""
        self._sim.observe(self.beam_indices, self.range_scale, True, self._obs)
        return self._observed(self._obs[0])

    def full_scan(self) -> np.ndarray:
        """All beams of the scan pattern at the current state [m] (noise included)."""
        return self._sim.scan(0)

    def get_state(self) -> dict:
        """Snapshot of everything that makes the next step what it will be (picklable)."""
        st = self._sim.status(0)
        return {
            "state": self.vehicle_state().tolist(),
            "pending": self.pending_steer().tolist(),
            "status": {k: getattr(st, k) for k in _STATUS_FIELDS},
            "lap_times": list(self._lap_times),
            "laps": self._laps,
            "np_random": self.np_random.bit_generator.state,
            "noise": self._sim.rng_state(0),
            "needs_reset": self._needs_reset,
            "trajectory": list(self._trajectory[-_TRAJECTORY_KEEP:]),
        }

    def set_state(self, snapshot: dict) -> None:
        """Continue exactly from a :meth:`get_state` snapshot."""
        try:
            from .._core import CarStatus

            self._sim.set_state(0, np.asarray(snapshot["state"], dtype=np.float64), snapshot["pending"])
            st = CarStatus()
            for k in _STATUS_FIELDS:
                setattr(st, k, snapshot["status"][k])
            self._sim.set_status(0, st)
            self._lap_times = list(snapshot["lap_times"])
            self._laps = int(snapshot["laps"])
            self.np_random.bit_generator.state = snapshot["np_random"]
            self._sim.set_rng_state(0, snapshot["noise"])
            self._needs_reset = bool(snapshot["needs_reset"])
            self._trajectory = [tuple(p) for p in snapshot.get("trajectory", [])]
            self._noise_seeded = True
        except (KeyError, TypeError, ValueError) as exc:
            raise SupsafeError(f"not an F1TenthEnv snapshot: {exc}") from None

    def attach_kernel(self, kernel: Any) -> None:
        """Draw ``kernel``'s slice at the car's heading under the car when rendering: an object with
        ``is_safe_many(poses)`` or ``is_safe(x, y, yaw)`` (a ViabilityKernel, or a Supervisor with a
        ``kernel``), or a boolean ``safe`` array [nx, ny, n_headings] with ``origin`` and
        ``cell_size``. None detaches."""
        if kernel is not None and not hasattr(kernel, "is_safe_many") and not hasattr(kernel, "is_safe") \
                and not hasattr(kernel, "safe"):
            inner = getattr(kernel, "kernel", None)
            if inner is None:
                raise SupsafeError("attach_kernel needs an object with is_safe_many/is_safe or a safe array")
            kernel = inner
        self._kernel = kernel

    # ---- internals --------------------------------------------------------------------------

    def _sim_beam_angles(self) -> np.ndarray:
        n, fov = self.settings.num_beams, self.settings.fov
        return np.linspace(-fov / 2, fov / 2, n) if n > 1 else np.zeros(1)

    def _command(self, action) -> tuple:
        # Fast path for the common shapes; np.asarray only when needed.
        try:
            a = action if isinstance(action, np.ndarray) else np.asarray(action, dtype=np.float64)
            flat = a.reshape(-1)
        except (TypeError, ValueError):
            raise SupsafeError(f"action must be an array of shape {self.action_space.shape}, got {action!r}") from None
        if (flat.shape[0],) != self.action_space.shape:
            raise SupsafeError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        a0 = float(flat[0])
        if not math.isfinite(a0):
            raise SupsafeError(f"action must be finite, got {action!r}")
        steer = (1.0 if a0 > 1.0 else -1.0 if a0 < -1.0 else a0) * self.max_steer
        if not self.speed_action:
            return steer, self.speed
        a1 = float(flat[1])
        if not math.isfinite(a1):
            raise SupsafeError(f"action must be finite, got {action!r}")
        return steer, speed_of_action(a1, self.speed_range)

    def _observed(self, beams: np.ndarray) -> np.ndarray:
        """The observation of ``beams`` (a copy), with the measured speed / max_speed appended when
        the agent chooses its speed."""
        if self.max_speed is None:
            return beams.copy()
        out = np.empty(beams.shape[0] + 1, dtype=np.float32)
        out[:-1] = beams
        out[-1] = min(max(float(self._sim.state(0)[3]) / self.max_speed, 0.0), 1.0)
        return out

    def _advance(self, steer: float, speed: float):
        if self._needs_reset:
            raise SupsafeError("call reset() before step()")
        prev_progress = self._info[0, INFO_INDEX["progress"]]
        self._act[0, 0] = steer
        self._act[0, 1] = speed
        self._sim.step_observe(self._act, self.substeps, self.beam_indices, self.range_scale, True, self._obs,
                               self._info)
        return self._finish_step(self._obs[0], prev_progress)

    def _finish_step(self, obs, prev_progress: float):
        """The step's result from the car's info row: termination on collision, truncation by the
        time limit, progress reward, render bookkeeping (shared with subclasses' _advance)."""
        row = self._info[0]
        obs = self._observed(obs)
        collided = bool(row[INFO_INDEX["collided"]])
        truncated = bool(not collided and self.time_limit is not None
                         and row[INFO_INDEX["time"]] >= self.time_limit - 1e-9)
        reward = -1.0 if collided else float(row[INFO_INDEX["progress"]] - prev_progress) / self._sim.centerline_length
        if self.render_mode is not None:
            self._trajectory.append((row[0], row[1]))
            if len(self._trajectory) > _TRAJECTORY_KEEP:
                del self._trajectory[: len(self._trajectory) - _TRAJECTORY_KEEP]
            if self.render_mode == "human":
                self.render()
        return obs, reward, collided, truncated, self._make_info(row)

    def _make_info(self, row) -> dict:
        laps = int(row[13])
        if laps > self._laps:
            self._lap_times.append(float(row[14]))
            self._laps = laps
        return {
            "pose": np.array((row[0], row[1], row[4])),
            "speed": float(row[3]),
            "steer": float(row[2]),
            "progress": float(row[12]),
            "s": float(row[10]),
            "laps": laps,
            "lap_times": list(self._lap_times),
            "lap_time": self._lap_times[-1] if self._lap_times else None,
            "collision": bool(row[8]),
            "time": float(row[9]),
        }


_STATUS_FIELDS = ("collision", "collided", "steps", "time", "s", "lateral", "segment", "progress", "laps",
                  "lap_start_time", "last_lap_time")
_TRAJECTORY_KEEP = 5000
