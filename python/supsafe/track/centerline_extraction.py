"""Centerline extraction: the loop a car drives, found in a map's free space (``supsafe map centerline``).

For a map without a centerline csv (a SLAM map, f1tenth_gym's example maps), on the map's drivable
cells (its own thresholds; unknown cells are *not* drivable; the image edge counts as a wall):

1. **Speckles.** Blobs of non-drivable cells in which no disc of diameter ``speckle`` (0.15 m) fits
   are removed: an opening of the obstacles *by reconstruction*, so a blob either survives whole or
   goes whole. Walls keep their exact shape (the track is not shrunk) and only blobs enclosed by free
   space and smaller than ``4 * speckle`` across are ever removed. (For the centerline only: the
   kernel sees such a blob as a wall unless the map is loaded with ``despeckle``, see
   :mod:`supsafe.track.despeckle`, whose blob labelling this shares.)
2. **Topology.** Each free part (4-connected) and its holes (8-connected blobs of obstacle it
   encloses). A hole of at least ``WALL_MIN_AREA`` m² and ``WALL_FRACTION`` of its part's largest
   hole is a *wall* the track goes around; a smaller one is an *obstacle in the corridor* (a box, a
   chair) and is joined, for the skeleton only, to the nearest other obstacle across its narrower
   gap, so the centerline passes on its wider side.
3. **Loop.** The skeleton of the free part (scikit-image) as a graph of 8-neighbour pixels; for a
   wall, a ray from inside it is cut and the shortest skeleton cycle crossing the ray once is the
   loop (it winds once around the wall; dead-end branches, the spurs, never lie on it). Exactly one
   loop is needed: none is "no loop" (a dead-end corridor, an open area), several are listed, and
   ``start`` picks the one nearest it.
4. **Shape.** Ordered counter-clockwise (``clockwise`` flips it), resampled every ``spacing`` m,
   smoothed with a periodic Gaussian (σ = ``SMOOTHING`` m, well under the corridor width, so it stays
   between the walls), started at ``start``, else at the loop point nearest the world origin when
   that lies in the corridor (where a SLAM run began), else mid-way along the straightest stretch.
5. **Widths.** ``w_right`` / ``w_left`` (to the right / left of the driving direction, the column
   order of ``NAME_centerline.csv``) are the distances to the nearest non-drivable cell centre on
   that side of the line (the wall cells the loop encloses are on one side, the rest on the other),
   from scipy's distance transform: the paper's convention (its files hold the distance-transform
   value, the same on both sides of its centred line).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Union

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree
from skimage.draw import line as draw_line
from skimage.morphology import disk, skeletonize

from .._core import OccupancyGrid
from ..errors import SupsafeError
from .despeckle import obstacle_blobs

__all__ = [
    "DEFAULT_SPACING",
    "DEFAULT_SPECKLE",
    "SMOOTHING",
    "WALL_FRACTION",
    "WALL_MIN_AREA",
    "centerline_widths",
    "drivable_cells",
    "extract_centerline",
    "write_centerline_csv",
]

DEFAULT_SPACING = 0.1  #: [m] between centerline points
DEFAULT_SPECKLE = 0.15  #: [m] obstacle blobs too thin to hold a disc this wide are noise
SMOOTHING = 0.2  #: [m] σ of the periodic Gaussian smoothing along the loop
WALL_MIN_AREA = 0.5  #: [m²] smallest hole in the free space that counts as a wall to drive around
WALL_FRACTION = 0.1  #: ... and it must be at least this fraction of its part's largest hole
_PART_FRACTION = 0.1  # free parts under this fraction of the largest one hold no candidate loop
_RECENTRE_PASSES = 1
_RECENTRE_MAX = 0.05  # [m] per pass
_RECENTRE_SMOOTHING = 0.15  # [m] σ after each pass
_MAX_RAY = 20.0  # [m] width reported on a side that has no wall at all

_EIGHT: np.ndarray = np.ones((3, 3), bool)

class _LoadedMap(Protocol):
    """What is used of a :class:`~supsafe.track.maps.TrackMap` (not imported: maps.load_map measures a
    plain x, y centerline with this module)."""

    @property
    def grid(self) -> OccupancyGrid: ...

    @property
    def yaml_path(self) -> Path: ...


MapLike = Union[_LoadedMap, OccupancyGrid]


@dataclass(frozen=True)
class _Frame:
    """Pixel coordinates (u = column, v = row, integers at cell centres, row 0 at the origin) <-> world."""

    resolution: float
    origin: tuple

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        ox, oy, yaw = self.origin
        mx = (uv[:, 0] + 0.5) * self.resolution
        my = (uv[:, 1] + 0.5) * self.resolution
        c, s = math.cos(yaw), math.sin(yaw)
        return np.column_stack([ox + c * mx - s * my, oy + s * mx + c * my])

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        ox, oy, yaw = self.origin
        dx, dy = xy[:, 0] - ox, xy[:, 1] - oy
        c, s = math.cos(yaw), math.sin(yaw)
        return np.column_stack([(c * dx + s * dy) / self.resolution - 0.5, (-s * dx + c * dy) / self.resolution - 0.5])


def _grid_of(track_map: MapLike) -> tuple:
    """(grid, name) of a TrackMap (anything with an OccupancyGrid ``grid`` and a ``yaml_path``) or an
    OccupancyGrid."""
    if isinstance(track_map, OccupancyGrid):
        return track_map, "map"
    if isinstance(getattr(track_map, "grid", None), OccupancyGrid) and hasattr(track_map, "yaml_path"):
        return track_map.grid, str(track_map.yaml_path)
    raise SupsafeError(f"expected a TrackMap or an OccupancyGrid, got {type(track_map).__name__}")


# ---------------------------------------------------------------------------------------------
# drivable cells


def drivable_cells(track_map: MapLike, *, speckle: float = DEFAULT_SPECKLE) -> np.ndarray:
    """The map's drivable cells (bool (ny, nx), row 0 at the origin) with noise speckles removed
    (step 1 of the module docstring)."""
    grid, _ = _grid_of(track_map)
    return _remove_speckles(grid.free_cells.astype(bool), grid.resolution, speckle)


def _remove_speckles(free: np.ndarray, resolution: float, speckle: float) -> np.ndarray:
    diameter_px = speckle / resolution
    if diameter_px < 2.0:
        return free.copy()  # speckles are below a pixel or two: nothing to remove
    labels, count, border = obstacle_blobs(free)  # padded: the image edge is a wall
    blocked = labels > 0
    if count <= 1:
        return free.copy()
    radius = max(1, int(round((diameter_px - 1.0) / 2.0)))
    survivors = np.unique(labels[ndimage.binary_erosion(blocked, structure=disk(radius), border_value=1)])
    keep = np.zeros(count + 1, bool)
    keep[survivors] = True
    keep[border] = True  # the outer wall, which holds the padding
    max_px = 4.0 * diameter_px
    for index, box in enumerate(ndimage.find_objects(labels), start=1):
        if box is not None and max(box[0].stop - box[0].start, box[1].stop - box[1].start) > max_px:
            keep[index] = True  # only small blobs are ever noise
    keep[0] = False
    return ~keep[labels][1:-1, 1:-1]


# ---------------------------------------------------------------------------------------------
# topology: free parts, their walls and obstacles


@dataclass
class _Part:
    """One free part, cropped to its bounding box (+1 px of wall) at (row0, col0) of the full grid."""

    row0: int
    col0: int
    free: np.ndarray  # bool crop: drivable cells of this part only
    walls: list  # bool crops, one per wall hole


def _free_parts(drivable: np.ndarray, resolution: float) -> list:
    labels, count = ndimage.label(np.pad(drivable, 1))  # padded: every crop below has a wall frame
    if count == 0:
        return []
    areas = np.bincount(labels.ravel())[1:]
    parts = []
    for index, box in enumerate(ndimage.find_objects(labels), start=1):
        if areas[index - 1] < _PART_FRACTION * areas.max():
            continue
        r0, c0 = box[0].start - 1, box[1].start - 1
        crop = labels[r0:box[0].stop + 1, c0:box[1].stop + 1] == index
        parts.append(_split_holes(crop, r0 - 1, c0 - 1, resolution))  # -1: back to unpadded rows/columns
    return parts


def _holes(free: np.ndarray) -> tuple:
    holes = ndimage.binary_fill_holes(free) & ~free
    labels, count = ndimage.label(holes, structure=_EIGHT)
    return labels, np.bincount(labels.ravel(), minlength=count + 1)[1:]


def _split_holes(free: np.ndarray, row0: int, col0: int, resolution: float) -> _Part:
    """Join the obstacles in the corridor to the nearest wall; keep the walls."""
    work = free.copy()
    for _ in range(8):  # joining two obstacles to each other makes one bigger obstacle: repeat
        labels, areas = _holes(work)
        if areas.size == 0:
            break
        threshold = max(WALL_MIN_AREA / resolution**2, WALL_FRACTION * areas.max())
        small = [i + 1 for i in range(areas.size) if areas[i] < threshold]
        if not small:
            break
        for index in small:
            _join_to_nearest(work, labels == index)
    labels, areas = _holes(work)
    threshold = max(WALL_MIN_AREA / resolution**2, WALL_FRACTION * areas.max()) if areas.size else 0
    walls = [labels == i + 1 for i in range(areas.size) if areas[i] >= threshold]
    return _Part(row0, col0, work, walls)


def _join_to_nearest(work: np.ndarray, hole: np.ndarray) -> None:
    """Block the straight gap between ``hole`` and the nearest other obstacle (in place)."""
    others = ~work & ~hole
    if not others.any():
        return
    _, (near_r, near_c) = ndimage.distance_transform_edt(~others, return_indices=True)
    rows, cols = np.nonzero(hole)
    gap = np.hypot(near_r[rows, cols] - rows, near_c[rows, cols] - cols)
    k = int(np.argmin(gap))
    rr, cc = draw_line(int(rows[k]), int(cols[k]), int(near_r[rows[k], cols[k]]), int(near_c[rows[k], cols[k]]))
    seam = np.zeros_like(work)
    seam[rr, cc] = True
    work &= ~ndimage.binary_dilation(seam, structure=_EIGHT)  # 3 px thick: no 8-connected skeleton slips through


# ---------------------------------------------------------------------------------------------
# loops on the skeleton


def _skeleton_graph(free: np.ndarray) -> tuple:
    skeleton = skeletonize(free)
    rows, cols = np.nonzero(skeleton)
    ids = np.full(skeleton.shape, -1, np.int64)
    ids[rows, cols] = np.arange(rows.size)
    heads, tails, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2: np.ndarray = rows + dr
        c2: np.ndarray = cols + dc
        ok = (r2 < skeleton.shape[0]) & (c2 >= 0) & (c2 < skeleton.shape[1])
        ok[ok] &= skeleton[r2[ok], c2[ok]]
        heads.append(ids[rows[ok], cols[ok]])
        tails.append(ids[r2[ok], c2[ok]])
        weights.append(np.full(int(ok.sum()), math.hypot(dr, dc)))
    return rows, cols, np.concatenate(heads), np.concatenate(tails), np.concatenate(weights)


def _loop_around(wall: np.ndarray, graph: tuple) -> np.ndarray | None:
    """Pixel (row, col) sequence of the shortest skeleton cycle winding once around ``wall``."""
    rows, cols, heads, tails, weights = graph
    wr, wc = np.nonzero(wall)
    r0, c0 = int(wr[0]), int(wc[0])
    # The ray runs along row r0 + 0.5 from column c0 to the right: an edge between rows r0 and r0 + 1
    # whose midpoint lies right of c0 crosses it.
    rh, rt = rows[heads], rows[tails]
    crossing = (np.minimum(rh, rt) == r0) & (np.maximum(rh, rt) == r0 + 1) & (cols[heads] + cols[tails] > 2 * c0)
    if not crossing.any():
        return None
    keep = ~crossing
    n = rows.size
    graph_cut = coo_matrix((weights[keep], (heads[keep], tails[keep])), shape=(n, n)).tocsr()
    a, b, w = heads[crossing], tails[crossing], weights[crossing]
    dist, pred = dijkstra(graph_cut, directed=False, indices=b, return_predecessors=True)
    total = dist[np.arange(b.size), a] + w
    k = int(np.argmin(total))
    if not np.isfinite(total[k]):
        return None
    path = [int(a[k])]
    while path[-1] != b[k]:
        path.append(int(pred[k, path[-1]]))
    path = np.array(path[::-1])
    return np.column_stack([rows[path], cols[path]])


@dataclass(frozen=True)
class _Loop:
    uv: np.ndarray  # (M, 2) pixel coordinates (u = column, v = row) in driving order of the skeleton
    xy: np.ndarray  # the same in world coordinates
    length: float


def _find_loops(drivable: np.ndarray, frame: _Frame) -> list:
    loops = []
    for part in _free_parts(drivable, frame.resolution):
        if not part.walls:
            continue
        graph = _skeleton_graph(part.free)
        for wall in part.walls:
            rc = _loop_around(wall, graph)
            if rc is None or len(rc) < 8:
                continue
            uv = np.column_stack([rc[:, 1] + part.col0, rc[:, 0] + part.row0]).astype(np.float64)
            xy = frame.to_world(uv)
            loops.append(_Loop(uv, xy, _closed_length(xy)))
    return loops


def _closed_length(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(np.vstack([xy, xy[:1]]), axis=0).T).sum())


def _describe_free(drivable: np.ndarray, resolution: float) -> str:
    labels, count = ndimage.label(drivable)
    area = np.bincount(labels.ravel())[1:].max() * resolution**2
    return f"{count} free part(s), the largest {area:.1f} m²"


def _pick_loop(loops: list, start: np.ndarray | None, name: str, drivable: np.ndarray, res: float) -> _Loop:
    if not loops:
        raise SupsafeError(
            f"{name}: no loop: the free space ({_describe_free(drivable, res)}) has no inner wall to drive "
            "around, so it is a dead-end corridor or an open area, not a closed track"
        )
    if start is not None:
        gaps = [float(cKDTree(loop.xy).query(start)[0]) for loop in loops]
        best = int(np.argmin(gaps))
        return loops[best]
    if len(loops) == 1:
        return loops[0]
    loops = sorted(loops, key=lambda lp: -lp.length)
    listed = "; ".join(f"{i + 1}) {lp.length:.1f} m through ({x:.2f}, {y:.2f})"
                       for i, (lp, (x, y)) in enumerate(zip(loops, _distinct_points(loops))))
    raise SupsafeError(
        f"{name}: several loops found ({len(loops)}): {listed}; pick one with --start X Y (a point on it)"
    )


def _distinct_points(loops: list) -> list:
    """A point on each loop, as far as possible from the other loops."""
    out = []
    for i, loop in enumerate(loops):
        others = np.vstack([lp.xy for j, lp in enumerate(loops) if j != i])
        far = cKDTree(others).query(loop.xy)[0]
        out.append(loop.xy[int(np.argmax(far))])
    return out


# ---------------------------------------------------------------------------------------------
# shape: order, resample, smooth, start


def _resample(xy: np.ndarray, spacing: float, s0: float = 0.0) -> np.ndarray:
    closed = np.vstack([xy, xy[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    n = max(8, int(round(s[-1] / spacing)))
    t = (s0 + np.arange(n) * s[-1] / n) % s[-1]
    return np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])


def _signed_area(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _arc_of_nearest(xy: np.ndarray, point: np.ndarray) -> tuple:
    """(arc length, distance) of the point on the closed polyline nearest ``point``."""
    closed = np.vstack([xy, xy[:1]])
    seg = np.diff(closed, axis=0)
    seg_len2 = np.maximum((seg**2).sum(axis=1), 1e-18)
    t = np.clip(((point - closed[:-1]) * seg).sum(axis=1) / seg_len2, 0.0, 1.0)
    nearest = closed[:-1] + t[:, None] * seg
    d = np.hypot(*(nearest - point).T)
    k = int(np.argmin(d))
    s = np.concatenate([[0.0], np.cumsum(np.sqrt(seg_len2))])
    return float(s[k] + t[k] * math.sqrt(seg_len2[k])), float(d[k])


def _straightest_arc(xy: np.ndarray, spacing: float) -> float:
    """Arc length at the middle of the stretch (~2 m) whose heading changes least."""
    d = np.roll(xy, -1, axis=0) - xy
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * (np.roll(heading, -1) - heading))))
    score = ndimage.uniform_filter1d(turn, max(3, int(round(2.0 / spacing))), mode="wrap")
    return float(np.argmin(score) * spacing)


# ---------------------------------------------------------------------------------------------
# widths


def _normals(xy: np.ndarray) -> np.ndarray:
    """Unit left normals of a closed polyline (central differences)."""
    tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-12)[:, None]
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def _fill_polygon(shape: tuple, uv: np.ndarray) -> np.ndarray:
    """Cells inside the closed polygon ``uv`` (pixel coordinates); a scanline fill, exact enough here:
    the line keeps clear of the walls, so no wall cell lies near the polygon's edge."""
    canvas = Image.new("1", (shape[1], shape[0]), 0)
    ImageDraw.Draw(canvas).polygon([(float(u), float(v)) for u, v in uv], fill=1)
    return np.asarray(canvas, dtype=bool)


class _WallSides:
    """Nearest non-drivable cell on each side of a closed line: the blocked cells the line encloses
    are on its left when it runs counter-clockwise, the others on its right. Built once per line;
    it still serves a line moved by a few centimetres (no wall cell changes side)."""

    def __init__(self, drivable: np.ndarray, frame: _Frame, xy: np.ndarray) -> None:
        self.drivable = drivable
        self.frame = frame
        uv = frame.to_pixels(xy)
        enclosed = _fill_polygon(drivable.shape, uv)
        blocked = ~drivable
        inside, outside = blocked & enclosed, blocked & ~enclosed
        self.sides = []  # (rows, cols) index arrays of the nearest wall cell, or None: right, then left
        for walls in ((outside, inside) if _signed_area(uv) > 0 else (inside, outside)):  # rotation keeps the sense
            self.sides.append(ndimage.distance_transform_edt(~walls, return_indices=True)[1] if walls.any() else None)

    def widths(self, xy: np.ndarray) -> np.ndarray:
        """(w_right, w_left) [m] of the points of ``xy``; 0 for a point in a wall cell."""
        uv = self.frame.to_pixels(xy)
        ny, nx = self.drivable.shape
        cells = np.clip(np.rint(uv).astype(np.int64), 0, [nx - 1, ny - 1])
        out = np.full((len(xy), 2), _MAX_RAY)
        for k, nearest in enumerate(self.sides):
            if nearest is not None:
                rows, cols = nearest[0][cells[:, 1], cells[:, 0]], nearest[1][cells[:, 1], cells[:, 0]]
                # to the wall cell's edge, not its centre: the widths of a corridor then add up to its width
                du = np.maximum(np.abs(cols - uv[:, 0]) - 0.5, 0.0)
                dv = np.maximum(np.abs(rows - uv[:, 1]) - 0.5, 0.0)
                out[:, k] = np.hypot(du, dv) * self.frame.resolution
        out[~self.drivable[cells[:, 1], cells[:, 0]]] = 0.0
        return out


def centerline_widths(track_map: MapLike, xy: np.ndarray, *, speckle: float = DEFAULT_SPECKLE) -> np.ndarray:
    """(N, 2) half-widths (w_right, w_left) [m] of a closed x, y centerline in driving order, measured
    from the map along each point's normal (see the module docstring); 0 for a point in a wall."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 3 or not np.isfinite(xy).all():
        raise SupsafeError(f"centerline_widths: expected (N >= 3, 2) finite x, y points, got shape {xy.shape}")
    grid, _ = _grid_of(track_map)
    frame = _Frame(grid.resolution, tuple(grid.origin))
    return _WallSides(drivable_cells(track_map, speckle=speckle), frame, xy).widths(xy)


# ---------------------------------------------------------------------------------------------
# the extractor


def extract_centerline(
    track_map: MapLike,
    *,
    clockwise: bool = False,
    start: Sequence[float] | None = None,
    spacing: float = DEFAULT_SPACING,
    speckle: float = DEFAULT_SPECKLE,
) -> np.ndarray:
    """(N, 4) centerline x, y, w_right, w_left [m] of the loop in a map's free space, in driving order
    (counter-clockwise unless ``clockwise``), starting at the loop point nearest ``start`` (x, y) when
    given; ``start`` also picks the loop where there are several. See the module docstring."""
    grid, name = _grid_of(track_map)
    if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0):
        raise SupsafeError(f"spacing must be a finite number > 0, got {spacing!r}")
    start_xy = None
    if start is not None:
        start_xy = np.asarray(start, dtype=np.float64).reshape(-1)
        if start_xy.shape != (2,) or not np.isfinite(start_xy).all():
            raise SupsafeError(f"start must be two finite numbers x, y, got {start!r}")
    frame = _Frame(grid.resolution, tuple(grid.origin))
    drivable = drivable_cells(track_map, speckle=speckle)
    if not drivable.any():
        raise SupsafeError(f"{name}: no drivable cells (check the yaml's negate, mode and thresholds)")
    loop = _pick_loop(_find_loops(drivable, frame), start_xy, name, drivable, grid.resolution)

    xy = loop.xy
    if (_signed_area(xy) > 0) == bool(clockwise):
        xy = xy[::-1]
    step = min(spacing, grid.resolution)
    xy = _smooth(_resample(xy, step), SMOOTHING / step)
    sides = _WallSides(drivable, frame, xy)
    for _ in range(_RECENTRE_PASSES):
        xy = _recentre(xy, sides)
    widths_here = sides.widths(xy)

    if start_xy is not None:
        s0, gap = _arc_of_nearest(xy, start_xy)
        if gap > float(np.max(widths_here)) + grid.resolution:
            raise SupsafeError(
                f"{name}: start ({start_xy[0]:g}, {start_xy[1]:g}) is {gap:.2f} m from the loop: it must lie in "
                "the track's corridor"
            )
    else:
        s0, gap = _arc_of_nearest(xy, np.zeros(2))
        if gap > float(np.max(widths_here)) or not _in_free(grid, 0.0, 0.0):
            s0 = _straightest_arc(xy, step)
    xy = _resample(xy, spacing, s0)
    return np.column_stack([xy, sides.widths(xy)])


def _smooth(xy: np.ndarray, sigma: float) -> np.ndarray:
    return np.column_stack([ndimage.gaussian_filter1d(xy[:, k], sigma, mode="wrap") for k in range(2)])


def _recentre(xy: np.ndarray, sides: _WallSides) -> np.ndarray:
    """Move each point half-way towards the middle between its walls (at most _RECENTRE_MAX), then
    smooth lightly and resample: smoothing cuts corners, this puts the line back in the middle."""
    w = sides.widths(xy)
    shift = np.clip(0.5 * (w[:, 1] - w[:, 0]), -_RECENTRE_MAX, _RECENTRE_MAX)
    step = float(np.mean(np.hypot(*np.diff(xy, axis=0).T)))
    moved = _smooth(xy + shift[:, None] * _normals(xy), _RECENTRE_SMOOTHING / step)
    return _resample(moved, step)


def _in_free(grid: OccupancyGrid, x: float, y: float) -> bool:
    cell = grid.world_to_cell(x, y)
    return cell is not None and grid.is_free(*cell)


def write_centerline_csv(path: str | os.PathLike[str], centerline: np.ndarray, *, comment: str = "") -> Path:
    """Write an (N, 4) centerline as ``x, y, w_right, w_left`` rows (the paper's layout, no header;
    ``#`` comment lines first, which :func:`supsafe.track.maps.load_centerline_csv` skips). The file
    appears whole or not at all (written beside, then renamed)."""
    path = Path(path)
    arr = np.asarray(centerline, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4 or not np.isfinite(arr).all():
        raise SupsafeError(f"{path}: a centerline to write must be (N, 4) finite values, got shape {arr.shape}")
    lines = [f"# {line}" for line in comment.splitlines() if line.strip()]
    lines += [",".join(f"{v:.4f}" for v in row) for row in arr]
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise SupsafeError(f"{path}: cannot write the centerline csv: {exc.strerror or exc}") from None
    return path
