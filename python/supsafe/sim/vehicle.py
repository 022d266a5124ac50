"""The F1Tenth vehicle model from Python: parameters from config dicts, and replay of recorded runs.

The model itself (single-track dynamics with the kinematic switch, bang-bang steering, P speed
control, RK4/Euler, steering FIFO delay) lives in C++ (`supsafe._core`) and matches f1tenth_gym
(f110_gym 0.2.1) to machine precision. This module adds what a user wants around it:

- :func:`params_from_dict` builds a validated :class:`VehicleParams` from a config mapping and
  rejects unknown keys (a typo like ``"a_mx"`` must not silently keep the default).
- :func:`replay` re-runs a sequence of (steer, speed) commands with f1tenth_gym's recording protocol.
- :func:`replay_recording` does the same for an f1tenth_gym recording (``.npz`` or mapping).
- :func:`one_step_predictions` predicts each recorded state from the previous one, the per-step
  consistency check that isolates model errors from the divergence of a long open-loop replay.

Non-finite commands never raise inside the C++ step: they make the state NaN. The functions here
check their inputs up front instead and raise :class:`~supsafe.errors.SupsafeError`.
"""

from __future__ import annotations

import ast
import math
import numbers
import os
from collections.abc import Mapping
from typing import Any, Union

import numpy as np

from .._core import (
    KINEMATIC_SPEED,
    MAX_STEER_DELAY,
    ActuatorInput,
    Integrator,
    Vehicle,
    VehicleParams,
    actuator_input,
    constrain_accel,
    constrain_steer_rate,
    dynamics,
    integrate,
)
from ..errors import SupsafeError

__all__ = [
    "KINEMATIC_SPEED",
    "MAX_STEER_DELAY",
    "STATE_NAMES",
    "ActuatorInput",
    "Integrator",
    "Vehicle",
    "VehicleParams",
    "actuator_input",
    "check_pose",
    "commands_array",
    "constrain_accel",
    "constrain_steer_rate",
    "dynamics",
    "integrate",
    "integrator_from_name",
    "one_step_predictions",
    "params_from_dict",
    "recording_params",
    "replay",
    "replay_recording",
    "state_at_rest",
]

#: Names of the 7 state entries, in order (metres, radians, seconds).
STATE_NAMES = ("x", "y", "steer", "speed", "yaw", "yaw_rate", "slip")

# f1tenth_gym's RaceCar.check_ttc zeroes state[3:] (speed, yaw, yaw rate, slip) on a collision.
_COLLISION_ZEROED = slice(3, 7)

IntegratorLike = Union[Integrator, str]


def params_from_dict(d: Mapping[str, Any] | None = None, **overrides: float) -> VehicleParams:
    """A validated :class:`VehicleParams` from a mapping (e.g. a YAML section), defaults elsewhere.

    Keyword ``overrides`` win over ``d``. Unknown keys, non-numeric values and values that fail
    :meth:`VehicleParams.validate` raise :class:`SupsafeError` naming the key.
    """
    merged: dict[str, Any] = {}
    if d is not None:
        if not isinstance(d, Mapping):
            raise SupsafeError(f"vehicle params must be a mapping, got {type(d).__name__}")
        merged.update(d)
    merged.update(overrides)
    known = VehicleParams.field_names()
    unknown = sorted(str(k) for k in merged if k not in known)
    if unknown:
        raise SupsafeError(
            f"unknown vehicle parameter(s) {', '.join(map(repr, unknown))}; known: {', '.join(known)}"
        )
    values: dict[str, float] = {}
    for key, value in merged.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise SupsafeError(f"vehicle parameter {key!r} must be a number, got {value!r}")
        values[key] = float(value)
    params = VehicleParams(**values)
    try:
        params.validate()
    except ValueError as exc:
        raise SupsafeError(str(exc)) from exc
    return params


def integrator_from_name(integrator: IntegratorLike) -> Integrator:
    """:class:`Integrator` from an enum member or a case-insensitive name ("RK4", "euler")."""
    if isinstance(integrator, Integrator):
        return integrator
    if isinstance(integrator, str):
        for member in Integrator:
            if member.name.lower() == integrator.strip().lower():
                return member
    names = ", ".join(m.name for m in Integrator)
    raise SupsafeError(f"unknown integrator {integrator!r}; expected one of {names}")


def commands_array(actions: Any) -> np.ndarray:
    """``actions`` as a contiguous float64 (N, 2) [steer rad, speed m/s] array of finite numbers (the
    commands a replay applies, one per physics step); raises SupsafeError naming the first bad row."""
    a = np.ascontiguousarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise SupsafeError(f"actions must have shape (N, 2) [steer, speed], got {a.shape}")
    if not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
        raise SupsafeError(f"actions must be finite; row {bad} is {a[bad].tolist()}")
    return a


def check_pose(pose: Any, name: str = "pose") -> tuple:
    """``pose`` as a tuple of 3 finite floats (x, y, yaw); ``name`` is the argument named in the error."""
    try:
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise SupsafeError(f"{name} must be 3 finite numbers (x, y, yaw), got {pose!r}")
    return float(p[0]), float(p[1]), float(p[2])


def state_at_rest(pose: Any, name: str = "pose") -> np.ndarray:
    """The 7-D state of a car standing at ``pose`` (x, y, yaw): zero steering, speed, yaw rate and
    slip, where f1tenth_gym's recordings start. ``name`` is the argument named in the error."""
    x, y, yaw = check_pose(pose, name)
    return np.array([x, y, 0.0, 0.0, yaw, 0.0, 0.0])


def _make_vehicle(integrator: IntegratorLike, params: VehicleParams | Mapping | None, dt: float,
                  steer_delay_steps: int) -> Vehicle:
    if params is None:
        params = VehicleParams()
    elif isinstance(params, Mapping):
        params = params_from_dict(params)
    elif not isinstance(params, VehicleParams):
        raise SupsafeError(f"params must be VehicleParams, a mapping or None, got {type(params).__name__}")
    try:
        return Vehicle(params, integrator_from_name(integrator), float(dt), int(steer_delay_steps))
    except ValueError as exc:
        raise SupsafeError(str(exc)) from exc


def replay(
    actions: Any,
    pose0: Any,
    integrator: IntegratorLike = "RK4",
    gym_compat: bool = True,
    params: VehicleParams | Mapping | None = None,
    *,
    dt: float = 0.01,
    steer_delay_steps: int = 2,
    collision: Any = None,
) -> np.ndarray:
    """Open-loop replay of (steer, speed) commands from a pose; the states after each step.

    Reproduces f1tenth_gym's recording protocol: the car starts at ``pose0`` = (x, y, yaw) at rest
    (zero steering, speed, yaw rate, slip) with the steering FIFO full of zeros, and with
    ``gym_compat`` first runs the one zero-action step f1tenth_gym's ``reset()`` runs (it shifts a zero
    through the FIFO and wraps a yaw outside [0, 2π)). ``actions`` is (N, 2) [steer rad, speed m/s],
    one row per physics step of ``dt``.

    ``collision`` (optional, N booleans) replays a *recorded* collision response: after each flagged
    step speed, yaw, yaw rate and slip are set to zero, which is what f1tenth_gym does to a car it
    finds in collision. Detecting collisions is the simulator's job, not this function's.

    Returns a float64 array (N, 7) [x, y, steer, speed, yaw, yaw_rate, slip].
    """
    a = commands_array(actions)
    start_state = state_at_rest(pose0, "pose0")
    stops = None
    if collision is not None:
        stops = np.asarray(collision).astype(bool).reshape(-1)
        if stops.shape[0] != a.shape[0]:
            raise SupsafeError(f"collision must have one flag per action ({a.shape[0]}), got {stops.shape[0]}")
    car = _make_vehicle(integrator, params, dt, steer_delay_steps)
    car.reset(start_state, 0.0)
    if gym_compat:
        car.step(0.0, 0.0)  # f1tenth_gym's reset() steps once with a zero action
    if stops is None or not stops.any():
        return car.rollout(a)
    # Roll out in C++ between recorded collisions; zero the state at each one.
    out = np.empty((a.shape[0], 7))
    start = 0
    for k in np.flatnonzero(stops):
        out[start : k + 1] = car.rollout(a[start : k + 1])
        out[k, _COLLISION_ZEROED] = 0.0
        car.reset(out[k], car.pending_steer)
        start = k + 1
    out[start:] = car.rollout(a[start:])
    return out


def one_step_predictions(
    states: Any,
    actions: Any,
    integrator: IntegratorLike = "RK4",
    params: VehicleParams | Mapping | None = None,
    *,
    dt: float = 0.01,
    steer_delay_steps: int = 2,
) -> np.ndarray:
    """Row k: the state after step k+1 predicted from the recorded ``states[k]`` under ``actions[k+1]``.

    The steering FIFO is set to the commands the recorded run had pending at that point (actions
    k+1−d … k, zeros before the start), so any difference from ``states[k+1]`` is a model error, not
    the accumulated divergence of an open-loop replay. Returns (N−1, 7).
    """
    a = commands_array(actions)
    s = np.ascontiguousarray(states, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 7 or s.shape[0] != a.shape[0]:
        raise SupsafeError(f"states must have shape ({a.shape[0]}, 7) to match actions, got {s.shape}")
    car = _make_vehicle(integrator, params, dt, steer_delay_steps)
    d = car.steer_delay_steps
    # Pad with the zeros the FIFO starts with, so pending[k] = padded[k+1 : k+1+d].
    padded = np.concatenate([np.zeros(d), a[:, 0]])
    out = np.empty((a.shape[0] - 1, 7)) if a.shape[0] else np.empty((0, 7))
    for k in range(a.shape[0] - 1):
        car.reset(s[k], padded[k + 1 : k + 1 + d] if d else 0.0)
        car.step(a[k + 1, 0], a[k + 1, 1])
        out[k] = car.state
    return out


def _load(source: str | os.PathLike | Mapping) -> Mapping:
    if isinstance(source, Mapping):
        return source
    try:
        with np.load(os.fspath(source), allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise SupsafeError(f"cannot read recording {os.fspath(source)!r}: {exc}") from exc


def recording_params(rec: Mapping) -> VehicleParams:
    """The :class:`VehicleParams` a recording was made with (its ``params`` entry: a dict or the
    repr of one, as f1tenth_gym recordings store it); defaults when absent."""
    raw = rec.get("params")
    if raw is None:
        return VehicleParams()
    if isinstance(raw, np.ndarray) and raw.shape == ():
        raw = raw.item()
    if isinstance(raw, str):
        try:
            raw = ast.literal_eval(raw)
        except (ValueError, SyntaxError) as exc:
            raise SupsafeError(f"recording params are not a dict literal: {raw[:80]!r}") from exc
    return params_from_dict(raw)


def replay_recording(source: str | os.PathLike | Mapping, gym_compat: bool = True) -> np.ndarray:
    """:func:`replay` of an f1tenth_gym recording (a ``.npz`` path or a mapping with its keys).

    Uses ``action``, ``pose0``, ``integrator``, ``timestep`` and ``params`` from the recording, and its
    ``collision`` flags to reproduce the gym's stop on collision. Returns (N, 7) states to compare with
    the recording's ``state``.
    """
    rec = _load(source)
    missing = [k for k in ("action", "pose0") if k not in rec]
    if missing:
        raise SupsafeError(f"recording lacks {', '.join(missing)}")
    integ = rec.get("integrator", "RK4")
    integ = integ.item() if isinstance(integ, np.ndarray) else integ
    dt = float(rec.get("timestep", 0.01))
    if not (math.isfinite(dt) and dt > 0):
        raise SupsafeError(f"recording timestep must be > 0, got {dt}")
    return replay(
        rec["action"],
        rec["pose0"],
        integrator=str(integ),
        gym_compat=gym_compat,
        params=recording_params(rec),
        dt=dt,
        collision=rec.get("collision"),
    )
