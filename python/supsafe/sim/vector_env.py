"""Many cars on one track in one process: gymnasium's VectorEnv over one C++ simulator call per step.

:class:`F1TenthVectorEnv` takes the options of :class:`~supsafe.sim.env.F1TenthEnv` (an
:class:`~supsafe.sim.env_options.EnvOptions`, or its fields as keywords) plus ``num_envs``,
and behaves as that many single environments would: with seeds ``seed + i`` (or a list of seeds)
car i sees exactly what ``F1TenthEnv`` reset with that seed sees, action for action. It follows
gymnasium 1.x's autoreset on the next step: after a car terminates or truncates, the next
``step()`` resets it (ignoring its action) and returns its first observation with reward 0 and
neither flag set. ``reset(options={"reset_mask": mask})`` resets only the masked cars.

``infos`` holds arrays (with gymnasium's ``_key`` masks): ``pose`` (N, 3), ``speed``, ``steer``,
``progress``, ``s``, ``laps``, ``lap_time`` (latest completed lap, NaN before the first),
``collision``, ``time``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import SupsafeError
from .env import load_track
from .env_options import EnvOptions
from .simulator import INFO_COLUMNS, INFO_INDEX, make_simulator, observation_beams
from .start_state import reset_state

__all__ = ["F1TenthVectorEnv"]


class F1TenthVectorEnv(VectorEnv):
    """``num_envs`` F1Tenth cars stepped together (see the module docstring). ``num_threads``
    splits the cars over threads (0: one per hardware thread)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        map: Any = None,
        *,
        track_map=None,
        render_mode: str | None = None,
        options: EnvOptions | None = None,
        **option_fields: Any,
    ) -> None:
        if render_mode is not None:
            raise SupsafeError("F1TenthVectorEnv does not render; render a single F1TenthEnv instead")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise SupsafeError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.track_map = load_track(map, track_map)
        self.options = o = EnvOptions.of(options, **option_fields)
        if o.max_speed is not None:
            raise SupsafeError("max_speed (the agent chooses its speed) is F1TenthEnv's; the vector env has no "
                               "speed observation yet")
        self.settings = settings = o.sim_settings()
        self.max_steer, self.speed, self.substeps = o.max_steer, o.speed, o.substeps
        self.period = o.period
        self.range_scale, self.time_limit = o.range_scale, o.time_limit
        self.speed_action, self.speed_range = o.speed_action, o.speed_range
        self.beam_indices = observation_beams(o.beams, settings.num_beams)
        self.random_start = o.random_start
        self.start_pose = o.start_pose

        self.single_observation_space = spaces.Box(0.0, 1.0, shape=(o.beams,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2 if o.speed_action else 1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n = self.num_envs
        self._sim = make_simulator(self.track_map, settings, n, 0)
        self._rngs: list = [None] * n
        self._act = np.zeros((n, 2))
        self._obs = np.zeros((n, o.beams), dtype=np.float32)
        self._info = np.zeros((n, len(INFO_COLUMNS)))
        self._prev_progress = np.zeros(n)
        self._autoreset: np.ndarray = np.zeros(n, dtype=bool)
        self._lap_time = np.full(n, np.nan)
        self._laps: np.ndarray = np.zeros(n, dtype=np.int64)
        self._started = False

    @property
    def simulator(self):
        """The underlying :class:`supsafe._core.Simulator` (num_envs cars)."""
        return self._sim

    # ---- VectorEnv API --------------------------------------------------------------------------

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset all cars (or ``options["reset_mask"]``). ``seed``: an int (car i gets seed + i), a list
        of per-car seeds (None entries keep their generator), or None. Other options as F1TenthEnv's."""
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape != (n,):
            raise SupsafeError(f"reset_mask must have {n} flags, got shape {np.shape(options.get('reset_mask'))}")
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, bool):
            raise SupsafeError(f"seed must be an int or {n} seeds, got {seed!r}")
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise SupsafeError(f"seed must be an int or {n} seeds, got {len(seeds)}")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0] if seeds[0] is not None else None)
        for i in np.flatnonzero(mask):
            self._reset_car(int(i), seeds[i], options)
        self._autoreset[mask] = False
        self._started = True
        self._sim.observe(self.beam_indices, self.range_scale, True, self._obs)
        self._sim.info_into(self._info)
        self._prev_progress[:] = self._info[:, INFO_INDEX["progress"]]
        return self._obs.copy(), self._infos()

    def step(self, actions):
        """One planner period for every car; out-of-space actions are clipped, NaN raises."""
        if not self._started:
            raise SupsafeError("call reset() before step()")
        a = np.asarray(actions, dtype=np.float64)
        width = 2 if self.speed_action else 1
        if a.shape not in ((self.num_envs, width),) and not (width == 1 and a.shape == (self.num_envs,)):
            raise SupsafeError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        a = a.reshape(self.num_envs, width)
        live = ~self._autoreset
        if not np.isfinite(a[live]).all():
            raise SupsafeError(f"actions must be finite, got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        self._act[:, 0] = a[:, 0] * self.max_steer
        if self.speed_action:
            lo, hi = self.speed_range
            self._act[:, 1] = lo + 0.5 * (a[:, 1] + 1.0) * (hi - lo)
        else:
            self._act[:, 1] = self.speed
        self._act[~live] = 0.0  # not read for resetting cars; keep the array finite

        resetting = np.flatnonzero(self._autoreset)
        for i in resetting:
            self._reset_car(int(i), None, {})
        self._sim.step_observe(self._act, self.substeps, self.beam_indices, self.range_scale, True, self._obs,
                               self._info, live.view(np.uint8))
        info = self._info
        collided = info[:, INFO_INDEX["collided"]] > 0
        terminated = collided & live
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.time_limit is not None:
            truncated = live & ~terminated & (info[:, INFO_INDEX["time"]] >= self.time_limit - 1e-9)
        progress = info[:, INFO_INDEX["progress"]]
        rewards = np.where(collided, -1.0, (progress - self._prev_progress) / self._sim.centerline_length)
        rewards[~live] = 0.0
        self._prev_progress[:] = progress
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, self._infos()

    def close_extras(self, **kwargs) -> None:
        pass

    # ---- internals --------------------------------------------------------------------------

    def _reset_car(self, i: int, seed: int | None, options: dict) -> None:
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
            self._sim.seed(i, int(self._rngs[i].integers(0, 2**63)))
        state = reset_state(self.track_map, self._sim, self._rngs[i], options, self.start_pose, self.random_start)
        self._sim.reset(i, state, options.get("pending"))
        self._lap_time[i] = np.nan
        self._laps[i] = 0

    def _infos(self) -> dict:
        info = self._info
        laps = info[:, INFO_INDEX["laps"]].astype(np.int64)
        new = laps > self._laps
        self._lap_time[new] = info[new, INFO_INDEX["last_lap_time"]]
        self._laps[:] = laps
        out = {
            "pose": info[:, [0, 1, 4]].copy(),
            "speed": info[:, INFO_INDEX["speed"]].copy(),
            "steer": info[:, INFO_INDEX["steer"]].copy(),
            "progress": info[:, INFO_INDEX["progress"]].copy(),
            "s": info[:, INFO_INDEX["s"]].copy(),
            "laps": laps,
            "lap_time": self._lap_time.copy(),
            "collision": info[:, INFO_INDEX["collided"]] > 0,
            "time": info[:, INFO_INDEX["time"]].copy(),
        }
        everyone: np.ndarray = np.ones(self.num_envs, dtype=bool)
        for key in list(out):
            out["_" + key] = everyone
        return out

    def vehicle_states(self) -> np.ndarray:
        """(num_envs, 7) true states."""
        return np.stack([self._sim.state(i) for i in range(self.num_envs)])
