"""The online loop on a real car: the car's vehicle model, its supervisor, and a trainer whose
state estimator uses that model (the ROS node, the real-time driver, the benchmark and the study
share them)."""

from __future__ import annotations

import time
from typing import Callable

from .. import _core
from ..errors import SupsafeError
from ..rl.train_config import speed_kernel_params
from ..safety.kernel import kernel_params, load_kernel
from ..safety.kernel_cache import get_kernel
from ..safety.supervisor import make_supervisor
from ..sim.reality import CAR_MODEL
from ..sim.vehicle import params_from_dict
from ..validation import int_in_range
from .config import OnlineConfig
from .estimator import StateEstimator
from .trainer import OnlineTrainer

__all__ = ["car_vehicle_params", "car_kernel_params", "car_supervisor", "make_trainer"]


def car_vehicle_params(overrides: dict | None = None):
    """The vehicle model the supervisor assumes on a real car: f1tenth_gym's parameters with the
    authors' conservative car values (μ 0.523, m 3.47 kg, a_max 8.5 m/s²), then ``overrides``."""
    return params_from_dict({**CAR_MODEL, **(overrides or {})})


def car_kernel_params(profile: str = "robust", *, max_speed: float | None = None, speeds: int | None = None,
                      mu: float | None = None, modes: int | None = None):
    """The car supervisor's kernel parameters: the profile's over :func:`car_vehicle_params` (its
    friction ``mu`` when given), ``modes`` steering levels (None: the profile's); with ``max_speed`` a
    robust kernel of (steering, speed) modes up to it (``speeds`` levels, None: one per 0.5 m/s)."""
    vehicle = car_vehicle_params(None if mu is None else {"mu": float(mu)})
    if max_speed is None:
        return kernel_params(profile, vehicle=vehicle, modes=modes)
    if profile != "robust":
        raise SupsafeError("max_speed needs the robust kernel profile (the paper profile has no speed modes)")
    return speed_kernel_params(max_speed, speeds, vehicle=vehicle, modes=modes)


def car_supervisor(track_map, *, profile: str = "robust", vehicle=None, kernel=None, cache_dir=None,
                   hold_periods: int = 2, period_s: float = 0.1, kernel_parameters=None):
    """A supervisor for a real car on ``track_map``: the kernel (built once and cached, or loaded
    from ``kernel``, a file) over :func:`car_vehicle_params` unless ``vehicle`` says otherwise.

    ``hold_periods``: the robust check certifies the agent's action held for that many control
    periods — in the kernel after each, drivable all along — so that a tick that comes up to
    ``(hold_periods - 1) · period_s`` late (a loaded computer; the F1Tenth mux drops a driver after
    0.2 s anyway) still finds the car in the kernel. The nominal check (one period) trusts every
    tick to be on time. The paper profile's check (0.25 s and 0.5 s) is kept as it is.
    ``kernel_parameters`` (e.g. :func:`car_kernel_params`) replace the profile's and ``vehicle``."""
    int_in_range("hold_periods", hold_periods, 1, 5)
    if kernel is not None:
        k = load_kernel(kernel, track_map)
    else:
        vp = vehicle if vehicle is not None else car_vehicle_params()
        chosen = kernel_parameters if kernel_parameters is not None else kernel_params(profile, vehicle=vp)
        k, _ = get_kernel(track_map, chosen, cache_dir=cache_dir)
    params = _core.SupervisorParams.for_kernel(k.params)
    if k.params.to_dict()["profile"] == "robust" and hold_periods > 1:
        params.horizon = hold_periods * period_s
        params.kernel_check_times = [(i + 1) * period_s for i in range(hold_periods)]
    return make_supervisor(track_map, k, supervisor_params=params)


def make_trainer(agent, supervisor, track_map, config: OnlineConfig | None = None, *, vehicle=None,
                 buffer=None, predict: bool = True, clock: Callable[[], float] = time.perf_counter) -> OnlineTrainer:
    """An :class:`OnlineTrainer` whose state estimator rolls late poses forward (``predict``) with
    ``vehicle`` (default :func:`car_vehicle_params`: the model the car supervisor's kernel uses)."""
    vp = vehicle if vehicle is not None else car_vehicle_params()
    est = StateEstimator(vp, dt=0.01, steer_delay_steps=2, predict=predict)
    return OnlineTrainer(agent, supervisor, track_map.centerline, config, buffer=buffer, estimator=est, clock=clock)
