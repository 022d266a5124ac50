"""Where a reset puts the car: the start state from the reset options, shared by the single and the
vector environment so that both draw alike (car i of a vector env seeded ``seed + i`` starts where a
single env seeded ``seed + i`` does)."""

from __future__ import annotations

import math

import numpy as np

from .._core import Simulator
from ..errors import SupsafeError
from ..track.maps import TrackMap
from .simulator import start_pose
from .vehicle import check_pose

__all__ = ["RESET_OPTIONS", "START_TRIES", "reset_state"]

#: The keys a reset's ``options`` may have.
RESET_OPTIONS = ("pose", "speed", "random", "state", "pending")
#: Random starts drawn before giving up on a track too narrow for the car.
START_TRIES = 100


def reset_state(track_map: TrackMap, sim: Simulator, rng: np.random.Generator, options: dict,
                fixed_pose: tuple | None, random_start: bool) -> np.ndarray:
    """The 7-D state a reset with ``options`` starts from: ``state`` as given, else the car at
    ``pose`` (or a random pose along the centerline, or ``fixed_pose``, or the centerline's start)
    at ``speed``. The car's footprint must be clear of the map's walls; ``sim`` (car 0's map) checks it."""
    if "state" in options:
        if "pose" in options or "speed" in options:
            raise SupsafeError("reset option 'state' excludes 'pose' and 'speed'")
        s = np.asarray(options["state"], dtype=np.float64).reshape(-1)
        if s.shape != (7,) or not np.isfinite(s).all():
            raise SupsafeError(f"reset state must be 7 finite numbers, got {options['state']!r}")
        _check_free(sim, (s[0], s[1], s[4]))
        return s
    speed = options.get("speed", 0.0)
    if isinstance(speed, bool) or not isinstance(speed, (int, float, np.floating, np.integer)) \
            or not math.isfinite(speed):
        raise SupsafeError(f"reset speed must be a finite number, got {speed!r}")
    random = bool(options.get("random", random_start))
    if "pose" in options:
        pose = check_pose(options["pose"])
        _check_free(sim, pose)
    elif random:
        for _ in range(START_TRIES):
            pose = start_pose(track_map, rng, random=True)
            if not sim.collides_at(*pose):
                break
        else:
            raise SupsafeError(f"map '{track_map.name}': no random start along the centerline where the car fits "
                               f"(tried {START_TRIES})")
    else:
        pose = fixed_pose if fixed_pose is not None else start_pose(track_map)
        _check_free(sim, pose)
    return np.array([pose[0], pose[1], 0.0, float(speed), pose[2], 0.0, 0.0])


def _check_free(sim: Simulator, pose) -> None:
    if sim.collides_at(float(pose[0]), float(pose[1]), float(pose[2])):
        raise SupsafeError(
            f"start pose ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f}) is inside a wall or off the map: "
            "the car's footprint overlaps an occupied cell"
        )
