"""Metrics of driven paths, as the paper reports them: distance, lap time, mean |steering|, total
curvature (Σ|κ| over the path's points), success rate, normalised lap time; and, for agents that
choose their speed, mean and max speed."""

from __future__ import annotations

import numpy as np

#: Mean lap times the paper normalises by (s, at 2 m/s) — Evans et al., simulation study.
PAPER_MEAN_LAP_TIME_S = {"aut": 46.7, "esp": 116.4, "gbr": 100.2, "mco": 86.6}


def _points(path) -> np.ndarray:
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"a path must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p[:, :2])):
        raise ValueError("a path must be finite")
    return p[:, :2]


def path_distance(path) -> float:
    """Σ‖Δp‖ over consecutive points [m]."""
    p = _points(path)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def curvatures(path, min_step: float = 1e-6) -> np.ndarray:
    """Discrete curvature at each interior point: the heading change between the segments before
    and after it, divided by the mean length of those two segments [1/m]. Points closer than
    `min_step` to their neighbour are merged first (a stopped car has no heading)."""
    p = _points(path)
    if len(p) >= 2:
        keep = np.concatenate(([True], np.linalg.norm(np.diff(p, axis=0), axis=1) > min_step))
        p = p[keep]
    if len(p) < 3:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    seg = np.linalg.norm(d, axis=1)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.angle(np.exp(1j * np.diff(heading)))  # wrapped into (-π, π]
    return turn / (0.5 * (seg[:-1] + seg[1:]))


def total_curvature(path) -> float:
    """Σ|κ| over the driven path [1/m] (the paper's 'total curvature')."""
    return float(np.sum(np.abs(curvatures(path))))


def mean_abs_steering(steering) -> float:
    """Mean |δ| of the applied steering commands [rad]."""
    s = np.asarray(steering, dtype=float)
    return float(np.mean(np.abs(s))) if s.size else 0.0


def success_rate(completed: int, attempted: int) -> float:
    """Completed / attempted test laps."""
    if attempted <= 0:
        raise ValueError("success rate needs at least one attempted lap")
    if not 0 <= completed <= attempted:
        raise ValueError(f"completed laps ({completed}) must lie in [0, {attempted}]")
    return completed / attempted


def normalised_lap_time(lap_time_s: float, track: str) -> float:
    """Lap time divided by the paper's mean lap time for that track (aut, esp, gbr, mco)."""
    key = track.lower()
    if key not in PAPER_MEAN_LAP_TIME_S:
        raise ValueError(f"no paper lap time for track {track!r}; known: {sorted(PAPER_MEAN_LAP_TIME_S)}")
    return lap_time_s / PAPER_MEAN_LAP_TIME_S[key]


def mean_speed(speeds) -> float:
    """Mean of measured speeds [m/s]; NaN when there are none."""
    v = np.asarray(speeds, dtype=float)
    return float(np.mean(v)) if v.size else float("nan")


def max_speed(speeds) -> float:
    """Highest measured speed [m/s]; NaN when there are none."""
    v = np.asarray(speeds, dtype=float)
    return float(np.max(v)) if v.size else float("nan")
