"""Does a centerline suit its map? The checks run before any expensive work (a kernel build, training),
so a mistake is one error line at once rather than "start pose ... is inside a wall" after the build.

- **Same frame**: the centerline's points lie in free cells of the map: all but a few (at most
  MAX_OUTSIDE_FRACTION, which a noise speckle or a chair on the line may take), and the first one,
  the start, always. A csv written in another frame than the map (the map's origin has a yaw the
  csv was not rotated by, or another origin) leaves many points in the walls or off the map.
- **Plausible clearance**: where the csv gives widths, the map's free space around the line (its
  distance field) is not much smaller than they say (a map saved at another resolution, say): the
  ratio of the two, at its 90th percentile (noise speckles and boxes shrink the distance field in
  places), is at least MIN_CLEARANCE_RATIO.
- **A loop**: the last point joins the first (within a few point spacings, and not across a wall).
  A corridor's centerline would otherwise be closed silently through the wall.

:func:`validate_track` raises on the first failure; :func:`outside_free` and :func:`closure` are the
figures, which ``supsafe map check`` reports as warnings instead.
"""

from __future__ import annotations

import math

import numpy as np

from .._core import OccupancyGrid
from ..errors import SupsafeError

__all__ = [
    "CLOSING_FACTOR",
    "MAX_OUTSIDE_FRACTION",
    "MIN_CLEARANCE_RATIO",
    "closure",
    "outside_free",
    "validate_track",
]

#: A closing gap over this many times the median point spacing: the centerline is not a loop.
CLOSING_FACTOR = 3.0
#: More of the centerline's points than this outside the free space: not the map's frame.
MAX_OUTSIDE_FRACTION = 0.05
#: The map's clearance at the line below this fraction of the csv's smaller width almost everywhere:
#: implausible.
MIN_CLEARANCE_RATIO = 0.5


def _in_free(grid: OccupancyGrid, x: float, y: float) -> bool:
    cell = grid.world_to_cell(float(x), float(y))
    return cell is not None and grid.is_free(*cell)


def outside_free(grid: OccupancyGrid, xy: np.ndarray) -> np.ndarray:
    """Bool per point: not in a free cell of ``grid`` (in a wall, in unknown space or off the map)."""
    return np.array([not _in_free(grid, x, y) for x, y in np.asarray(xy)[:, :2]], dtype=bool)


def _segment_in_free(grid: OccupancyGrid, a: np.ndarray, b: np.ndarray) -> bool:
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / (0.5 * grid.resolution))))
    return all(_in_free(grid, *(a + t * (b - a))) for t in np.linspace(0.0, 1.0, n))


def closure(grid: OccupancyGrid, xy: np.ndarray) -> tuple:
    """(closes, gap [m], across_wall) of a centerline in driving order, loop not repeated: ``closes``
    when its last point is within CLOSING_FACTOR median spacings of the first and the straight way
    back to it stays in free space."""
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    gap = float(np.hypot(*(xy[0] - xy[-1])))
    spacing = float(np.median(np.hypot(*np.diff(xy, axis=0).T)))
    across_wall = not _segment_in_free(grid, xy[-1], xy[0])
    return gap <= CLOSING_FACTOR * spacing and not across_wall, gap, across_wall


def validate_track(track_map) -> None:
    """Raise :class:`SupsafeError` (one line) unless the centerline of ``track_map`` (a
    :class:`~supsafe.track.maps.TrackMap`, which imports this module), if it has one, is in the map's
    frame, has plausible clearance and closes (see the module docstring)."""
    arr = track_map.centerline_array
    if arr is None:
        return
    grid = track_map.grid
    where = track_map.centerline_path or track_map.yaml_path
    outside = outside_free(grid, arr)
    if outside.mean() > MAX_OUTSIDE_FRACTION:
        k = int(np.argmax(outside))
        ox, oy, yaw = (float(v) for v in grid.origin)
        raise SupsafeError(
            f"{where}: {int(outside.sum())} of {len(arr)} centerline points lie outside the map's free space "
            f"(the first at ({arr[k, 0]:.2f}, {arr[k, 1]:.2f})): is the centerline in the map's frame? (the map's "
            f"origin is ({ox:g}, {oy:g}, yaw {yaw:g}) in {track_map.yaml_path.name})"
        )
    if outside[0]:
        raise SupsafeError(
            f"{where}: the centerline's first point, the start, ({arr[0, 0]:.2f}, {arr[0, 1]:.2f}) is not in the map's "
            "free space: start the csv elsewhere (or `supsafe map centerline --start X Y`)"
        )
    narrower = arr[:, 2:4].min(axis=1)
    rated = narrower > 0
    if rated.any():
        clearance = np.array([grid.distance(float(x), float(y)) for x, y in arr[rated, :2]])
        ratio = float(np.percentile(clearance / narrower[rated], 90))
        if ratio < MIN_CLEARANCE_RATIO:
            raise SupsafeError(
                f"{where}: implausible clearance: the map's walls are {float(np.median(clearance)):.2f} m from the "
                f"centerline (median), its widths say {float(np.median(narrower[rated])):.2f} m: another scale or "
                f"frame than the map's (resolution {grid.resolution:g} m)?"
            )
    closes, gap, across_wall = closure(grid, arr)
    if not closes:
        raise SupsafeError(
            f"{where}: the centerline does not close: {gap:.2f} m from its last point to its first"
            + (", across a wall" if across_wall else "")
            + ": a track must be a loop (a corridor is not); `supsafe map centerline` finds a map's loop"
        )
