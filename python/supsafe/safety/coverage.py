"""How much of a track's centerline a viability kernel covers.

The centerline is sampled every kernel cell (``kernel.cell_size``). A sample is *covered* when the
kernel has a safe state there that a car following the centerline could be in:

* heading along the centerline's tangent, or one heading bin either side of it, and
* steering in the kernel's steering bin nearest the curvature's steering ``atan(wheelbase · κ)``
  (κ over ±``CURVATURE_WINDOW`` m of the line, clamped to ±max_steer), or one bin either side.

The steering tolerance is one bin, not "any bin": a car on the line steers about the curvature's
steering, and a state it cannot be in (hard left on a straight) says nothing about whether it can
be kept safe. For the paper profile (one steering bin) the steering is not part of the state.
A speed kernel (``params.speeds >= 2``) covers a sample when such a state is safe at some *moving*
speed level (a standstill is safe almost everywhere and says nothing about driving the track).

The result also names the uncovered places by map coordinates: the longest uncovered stretch and the
narrowest uncovered place, with the track width there (``w_right + w_left`` of the centerline csv,
interpolated), so a message can say where a kernel fails and how narrow the track is there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._core import ViabilityKernel
from ..errors import SupsafeError
from ..track.maps import TrackMap, missing_centerline_hint

__all__ = ["CURVATURE_WINDOW", "Coverage", "Place", "Stretch", "centerline_coverage", "centerline_samples",
           "floor_percent"]

#: Half-length of the window over which the centerline's curvature is measured [m].
CURVATURE_WINDOW = 0.25


def floor_percent(fraction: float) -> int:
    """A coverage fraction as whole percent, rounded down: 89.6 % reads 89, not the 90 % a target of
    90 % would then seem to meet."""
    return int(math.floor(100.0 * float(fraction) + 1e-9))


@dataclass(frozen=True)
class Place:
    """A point of the centerline: map coordinates [m] and the track width there [m]."""

    x: float
    y: float
    width: float

    def __str__(self) -> str:
        return f"({self.x:.2f}, {self.y:.2f}), {self.width:.2f} m wide"


@dataclass(frozen=True)
class Stretch:
    """A run of uncovered centerline samples: where it starts and ends, its length along the line,
    and its narrowest place."""

    start: tuple
    end: tuple
    length: float
    narrowest: Place

    def __str__(self) -> str:
        return (f"{self.length:.2f} m from ({self.start[0]:.2f}, {self.start[1]:.2f}) to "
                f"({self.end[0]:.2f}, {self.end[1]:.2f})")


@dataclass(frozen=True)
class Coverage:
    """What :func:`centerline_coverage` found."""

    fraction: float  #: covered samples / samples
    samples: int
    covered: int
    spacing: float  #: sample spacing along the centerline (the kernel's cell size) [m]
    narrowest_passage: Place  #: the narrowest place of the whole centerline
    longest_uncovered: Stretch | None  #: None when everything is covered
    narrowest_uncovered: Place | None  #: None when everything is covered
    mask: np.ndarray = field(repr=False)  #: bool per sample
    points: np.ndarray = field(repr=False)  #: (samples, 2) x, y

    def describe(self) -> str:
        """One line: the fraction and, when something is uncovered, where."""
        text = f"covered {floor_percent(self.fraction)} % of the centerline"
        if self.narrowest_uncovered is None:
            return text
        return (f"{text}: narrowest uncovered place {self.narrowest_uncovered}; "
                f"longest uncovered stretch {self.longest_uncovered}")

    def to_dict(self) -> dict:
        def place(p: Place | None):
            return None if p is None else {"x": p.x, "y": p.y, "width": p.width}

        longest = self.longest_uncovered
        return {
            "fraction": self.fraction,
            "samples": self.samples,
            "covered": self.covered,
            "spacing": self.spacing,
            "narrowest_passage": place(self.narrowest_passage),
            "narrowest_uncovered": place(self.narrowest_uncovered),
            "longest_uncovered": None if longest is None else {
                "start": list(longest.start), "end": list(longest.end), "length": longest.length,
                "narrowest": place(longest.narrowest)},
        }


def centerline_samples(track_map: TrackMap, spacing: float) -> tuple:
    """``(xy, heading, curvature, width)`` of the closed centerline resampled every ~``spacing`` m."""
    if track_map.centerline_array is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: its coverage cannot be measured; "
                           + missing_centerline_hint(track_map.yaml_path))
    arr = np.asarray(track_map.centerline_array, dtype=np.float64)
    closed = np.vstack([arr, arr[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed[:, :2], axis=0).T))])
    n = max(int(round(s[-1] / spacing)), 8)
    ds = s[-1] / n
    t = np.arange(n) * ds
    cols = [np.interp(t, s, closed[:, k]) for k in range(4)]
    xy = np.column_stack(cols[:2])
    d = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    k = max(1, int(round(CURVATURE_WINDOW / ds)))
    turn = np.angle(np.exp(1j * (np.roll(heading, -k) - np.roll(heading, k))))
    curvature = turn / (2 * k * ds)
    return xy, heading, curvature, cols[2] + cols[3]


def _runs(mask: np.ndarray) -> list:
    """(start, length) of the cyclic runs of True in ``mask``."""
    n = len(mask)
    if mask.all():
        return [(0, n)]
    first_false = int(np.argmin(mask))
    rolled = np.roll(mask, -first_false)
    runs, k = [], 0
    while k < n:
        if rolled[k]:
            j = k
            while j < n and rolled[j]:
                j += 1
            runs.append(((k + first_false) % n, j - k))
            k = j
        else:
            k += 1
    return runs


def centerline_coverage(kernel: ViabilityKernel, track_map: TrackMap) -> Coverage:
    """The fraction of centerline samples (one per kernel cell) where ``kernel`` has a safe state
    heading along the centerline with the steering near the curvature's (see the module docstring),
    and where the uncovered ones are."""
    if kernel.map_hash != track_map.grid.hash:
        raise SupsafeError(f"centerline_coverage: the kernel was not built for map '{track_map.name}'")
    xy, heading, curvature, width = centerline_samples(track_map, kernel.cell_size)
    n = len(xy)
    params = kernel.params
    vehicle = params.vehicle.to_dict()
    wheelbase = vehicle["lf"] + vehicle["lr"]
    dh = 2.0 * math.pi / kernel.headings
    yaws = [heading + j * dh for j in (-1, 0, 1)]
    queries = []
    if kernel.steer_bins == 1:
        for yaw in yaws:
            queries.append(np.column_stack([xy, yaw]))
    else:
        steer = np.clip(np.arctan(wheelbase * curvature), -params.max_steer, params.max_steer)
        bins = np.array([kernel.steer_bin(float(v)) for v in steer])
        centres = np.array([kernel.mode_steer(m) for m in range(kernel.steer_bins)])
        for j in (-1, 0, 1):
            near = centres[np.clip(bins + j, 0, kernel.steer_bins - 1)]
            for yaw in yaws:
                queries.append(np.column_stack([xy, yaw, near]))
    if params.speeds > 1:
        levels = [params.speed_level(k) for k in range(1, params.speeds + 1)]
        queries = [np.column_stack([q, np.full(n, v)]) for q in queries for v in levels]
    safe = kernel.is_safe_many(np.vstack(queries)).reshape(len(queries), n)
    mask = safe.any(axis=0)

    def place(i: int) -> Place:
        return Place(float(xy[i, 0]), float(xy[i, 1]), float(width[i]))

    ds = float(np.hypot(*(xy[1] - xy[0]))) if n > 1 else kernel.cell_size
    longest = narrowest_uncovered = None
    uncovered = ~mask
    if uncovered.any():
        runs = _runs(uncovered)
        start, length = max(runs, key=lambda r: r[1])
        idx = (start + np.arange(length)) % n
        longest = Stretch(tuple(float(v) for v in xy[idx[0]]), tuple(float(v) for v in xy[idx[-1]]),
                          length * ds, place(int(idx[np.argmin(width[idx])])))
        where = np.flatnonzero(uncovered)
        narrowest_uncovered = place(int(where[np.argmin(width[where])]))
    covered = int(mask.sum())
    return Coverage(
        fraction=covered / n,
        samples=n,
        covered=covered,
        spacing=ds,
        narrowest_passage=place(int(np.argmin(width))),
        longest_uncovered=longest,
        narrowest_uncovered=narrowest_uncovered,
        mask=mask,
        points=xy,
    )
