"""Narrow test tracks: lab-sized maps of the kind on which a kernel with fixed discretisation can
come out empty (issue 12), for users and tests alike.

Three families, each a :class:`~supsafe.track.generator.GeneratedTrack` (image + centerline with
per-side widths) that :func:`~supsafe.track.generator.write_track` writes as yaml + png + centerline csv:

* :func:`narrow_loop` — a generated loop (:func:`~supsafe.track.generator.generate_track`) with a
  narrow corridor (0.7–1.2 m).
* :func:`hallway_loop` — a rectangular corridor loop like a lab building's hallways: straight walls
  with sharp 90° corners, a different width on each side (≈0.7–1.6 m), and boxes put against a wall
  (each leaves a gap of at least ``MIN_GAP``). The centerline is the rectangle with rounded corners
  (radius ``corner_radius``), moved to the middle of the gap beside each box with smooth ramps.
* :func:`hairpin_loop` — a paperclip: two straights joined by U-turns of a radius close to the
  car's smallest turning radius (0.33 m / tan 0.4 ≈ 0.78 m).
* :func:`square_room` — a hallway round a block as a SLAM map has it: square corners everywhere (no
  rounded centerline: the centerline is the one :func:`~supsafe.track.centerline_extraction.extract_centerline`
  finds), a box against a wall, and the world origin — where an extracted centerline starts — in a
  corner, where a car started facing along the centerline has no safe action at 1 m/s (measured:
  13 modes, and 9 modes with 121 headings; 0.2 m further on it has).

:data:`NARROW_TRACKS` names the set the tests and ``benchmarks/bench_kernel_choice.py`` use;
:func:`write_narrow_tracks` writes them into a folder. Every track but the room starts at the world
origin facing +x on a straight, driven counter-clockwise.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from .._core import OccupancyGrid
from ..errors import SupsafeError
from .centerline_extraction import centerline_widths, extract_centerline
from .generator import GeneratedTrack, generate_track, write_track

__all__ = [
    "MIN_GAP",
    "NARROW_TRACKS",
    "Box",
    "hairpin_loop",
    "hallway_loop",
    "make_narrow_track",
    "narrow_loop",
    "square_room",
    "write_narrow_tracks",
]

PathLike = Union[str, "os.PathLike[str]"]

#: The narrowest gap a box may leave in a corridor [m] (the issue's drivable-track bound).
MIN_GAP = 0.7
_SPACING = 0.1      # centerline point spacing [m], as the generator's
_RAMP = 1.5         # the centerline moves beside a box over this distance before and after it [m]
_BOX_CLEAR = 0.2    # ... and is fully moved this far before and after the box [m]
_BORDER = 0.5       # occupied margin around the track [m]


@dataclass(frozen=True)
class Box:
    """An obstacle against one wall of a hallway side: ``side`` 0 bottom, 1 right, 2 top, 3 left (in
    driving order from the start), centred at ``at`` (0..1 along the side's straight part),
    ``length`` along the corridor and ``depth`` into it [m], on the ``inner`` wall (the one the
    loop goes around) or the outer one."""

    side: int
    at: float
    length: float
    depth: float
    inner: bool = False


# ---------------------------------------------------------------------------------------------
# shared geometry


def _closed_resample(xy: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ~``spacing`` m along the closed polyline ``xy`` (first point kept)."""
    closed = np.vstack([xy, xy[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    n = max(int(round(s[-1] / spacing)), 16)
    t = np.arange(n) * (s[-1] / n)
    return np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])


def _left_normals(xy: np.ndarray) -> np.ndarray:
    d = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    return np.column_stack([-d[:, 1], d[:, 0]])


def _frame(xy_lo: np.ndarray, xy_hi: np.ndarray, resolution: float) -> tuple:
    """(origin, nx, ny, cell-centre X, Y) of a pixel grid covering [lo, hi] plus the border."""
    lo = xy_lo - _BORDER
    hi = xy_hi + _BORDER
    ox = round(math.floor(lo[0] / resolution) * resolution, 9)
    oy = round(math.floor(lo[1] / resolution) * resolution, 9)
    nx = int(math.ceil((hi[0] - ox) / resolution))
    ny = int(math.ceil((hi[1] - oy) / resolution))
    xs = ox + (np.arange(nx) + 0.5) * resolution
    ys = oy + (np.arange(ny) + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)  # row 0 at the origin
    return (ox, oy, 0.0), nx, ny, X, Y


def _track(free: np.ndarray, xy: np.ndarray, resolution: float, origin: tuple, *, width: float, seed: int,
           kappa_limit: float) -> GeneratedTrack:
    """A GeneratedTrack from a free mask (row 0 at the origin) and its centerline x, y."""
    if free[0].any() or free[-1].any() or free[:, 0].any() or free[:, -1].any():
        raise SupsafeError("narrow track: the track touches the image edge")  # a bug in the builders
    grid = OccupancyGrid(np.ascontiguousarray(free.astype(np.uint8)), resolution, origin)
    widths = centerline_widths(grid, xy)
    seg = np.roll(xy, -1, axis=0) - xy
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.angle(np.exp(1j * (ang - np.roll(ang, 1))))
    kappa = turn / (0.5 * (seg_len + np.roll(seg_len, 1)))
    return GeneratedTrack(
        image=np.where(free[::-1], 255, 0).astype(np.uint8),
        centerline=np.column_stack([xy, widths]),
        resolution=resolution,
        origin=origin,
        width=width,
        seed=seed,
        length=float(seg_len.sum()),
        max_curvature=float(np.abs(kappa).max()),
        curvature_limit=kappa_limit,
        min_wall=0.0,
    )


def _car_turn_limit() -> float:
    return math.tan(0.4) / 0.33  # the default car's largest curvature [1/m]


# ---------------------------------------------------------------------------------------------
# the three families


def narrow_loop(width: float = 0.9, length: float = 25.0, seed: int = 0, resolution: float = 0.05) -> GeneratedTrack:
    """A generated loop (see :mod:`supsafe.track.generator`) with a narrow corridor of ``width`` m."""
    return generate_track(length, width, seed, resolution)


def hallway_loop(
    perimeter: float = 19.0,
    widths: Sequence[float] = (1.4, 1.2, 1.6, 1.3),
    boxes: Sequence[Box] = (),
    *,
    height: float = 4.0,
    corner_radius: float = 0.9,
    resolution: float = 0.05,
) -> GeneratedTrack:
    """A rectangular hallway loop: the centerline rectangle is ``height`` m tall and as long as makes the
    rounded-corner centerline ``perimeter`` m; ``widths`` are the corridor widths of the bottom, right,
    top and left sides (the start is mid-bottom, facing +x); ``boxes`` go against a wall, each leaving
    at least :data:`MIN_GAP` free across the corridor."""
    w = [float(v) for v in widths]
    if len(w) != 4 or min(w) < MIN_GAP:
        raise SupsafeError(f"hallway: widths must be four values >= {MIN_GAP} m, got {list(widths)}")
    r = float(corner_radius)
    b = float(height)
    a = 0.5 * (perimeter + (8.0 - 2.0 * math.pi) * r) - b
    if a < 2 * r + 1.0 or b < 2 * r + 1.0 or b - 0.5 * (w[0] + w[2]) < 0.3 or a - 0.5 * (w[1] + w[3]) < 0.3:
        raise SupsafeError(f"hallway: perimeter {perimeter} m, height {height} m leave no room for the inner wall")
    # Centerline: a rounded rectangle with corners (0, 0), (a, 0), (a, b), (0, b), started mid-bottom.
    dense = []
    corners = [((a - r, r), -0.5 * math.pi), ((a - r, b - r), 0.0), ((r, b - r), 0.5 * math.pi), ((r, r), math.pi)]
    side_lines = [((r, 0.0), (a - r, 0.0)), ((a, r), (a, b - r)), ((a - r, b), (r, b)), ((0.0, b - r), (0.0, r))]
    for k in range(4):
        (x0, y0), (x1, y1) = side_lines[k]
        n = max(int(math.hypot(x1 - x0, y1 - y0) / 0.01), 2)
        t = np.linspace(0.0, 1.0, n, endpoint=False)
        dense.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
        (cx, cy), phi0 = corners[k]
        phi = phi0 + np.linspace(0.0, 0.5 * math.pi, 200, endpoint=False)
        dense.append(np.column_stack([cx + r * np.cos(phi), cy + r * np.sin(phi)]))
    xy = np.vstack(dense)
    xy = np.roll(xy, -int(np.argmin(np.hypot(xy[:, 0] - 0.5 * a, xy[:, 1]) + (xy[:, 1] > 0.5 * b) * 1e9)), axis=0)
    xy = _closed_resample(xy, 0.02)

    # Free space: one strip per side, each long enough to fill the corners of its neighbours.
    half = [0.5 * v for v in w]
    strips = [
        (-half[3], a + half[1], -half[0], half[0]),
        (a - half[1], a + half[1], -half[0], b + half[2]),
        (-half[3], a + half[1], b - half[2], b + half[2]),
        (-half[3], half[3], -half[0], b + half[2]),
    ]
    origin, nx, ny, X, Y = _frame(np.array([-max(half), -max(half)]), np.array([a + max(half), b + max(half)]),
                                  resolution)
    free = np.zeros((ny, nx), dtype=bool)
    for x0, x1, y0, y1 in strips:
        free |= (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)

    # Boxes, and the centerline moved beside them.
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    total = s[-1] + float(np.hypot(*(xy[0] - xy[-1])))
    shift = np.zeros(len(xy))
    for box in boxes:
        if box.side not in (0, 1, 2, 3) or not 0.0 < box.at < 1.0 or box.length <= 0 or box.depth <= 0:
            raise SupsafeError(f"hallway: bad box {box}")
        gap = w[box.side] - box.depth
        if gap < MIN_GAP - 1e-9:
            raise SupsafeError(f"hallway: {box} leaves {gap:.2f} m, under {MIN_GAP} m")
        (x0, y0), (x1, y1) = side_lines[box.side]
        cx, cy = x0 + box.at * (x1 - x0), y0 + box.at * (y1 - y0)
        ux, uy = (x1 - x0) / math.hypot(x1 - x0, y1 - y0), (y1 - y0) / math.hypot(x1 - x0, y1 - y0)
        nlx, nly = -uy, ux  # left of the driving direction: towards the inner wall
        sign = 1.0 if box.inner else -1.0
        wall = sign * half[box.side]
        near, far = wall, wall - sign * box.depth
        corners_xy = np.array([[cx + ux * du + nlx * dn, cy + uy * du + nly * dn]
                               for du in (-0.5 * box.length, 0.5 * box.length) for dn in (near, far)])
        bx0, by0 = corners_xy.min(axis=0)
        bx1, by1 = corners_xy.max(axis=0)
        free &= ~((X >= bx0) & (X <= bx1) & (Y >= by0) & (Y <= by1))
        sc = s[int(np.argmin(np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)))]
        d = np.abs((s - sc + 0.5 * total) % total - 0.5 * total) - (0.5 * box.length + _BOX_CLEAR)
        weight = np.where(d <= 0, 1.0, np.where(d < _RAMP, 0.5 * (1 + np.cos(np.pi * np.clip(d, 0, _RAMP) / _RAMP)), 0))
        shift += weight * (-sign) * 0.5 * box.depth
    xy = _closed_resample(xy + shift[:, None] * _left_normals(xy), _SPACING)
    start = xy[0].copy()  # mid-bottom, (a/2, 0): moved to the world origin
    xy = xy - start
    origin = (round(origin[0] - float(start[0]), 9), round(origin[1] - float(start[1]), 9), 0.0)
    return _track(free, xy, resolution, origin, width=min(w), seed=0, kappa_limit=_car_turn_limit())


def hairpin_loop(radius: float = 0.95, width: float = 1.0, straight: float = 5.0, *,
                 resolution: float = 0.05) -> GeneratedTrack:
    """A paperclip: two ``straight`` m straights joined by U-turns of centerline ``radius`` m, in a
    corridor ``width`` m wide (the wall between the straights is 2·radius − width thick)."""
    if not 0.3 < width < 2.0 * radius - 0.2:
        raise SupsafeError(f"hairpin: width {width} m needs a wall between the straights: under 2 * radius - 0.2 m")
    R, L = float(radius), float(straight)
    # Spine from (-L/2, R) to (L/2, R); the centerline is every point at distance R from it.
    phi = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 400, endpoint=False)
    t = np.linspace(0.0, 1.0, 400, endpoint=False)
    pieces = [
        np.column_stack([-0.5 * L + L * t, np.zeros_like(t)]) + [0.0, 0.0],
        np.column_stack([0.5 * L + R * np.cos(phi), R + R * np.sin(phi)]),
        np.column_stack([0.5 * L - L * t, np.full_like(t, 2 * R)]),
        np.column_stack([-0.5 * L + R * np.cos(phi + math.pi), R + R * np.sin(phi + math.pi)]),
    ]
    xy = np.vstack(pieces)
    xy = np.roll(xy, -int(np.argmin(np.hypot(xy[:, 0], xy[:, 1]))), axis=0)
    xy = _closed_resample(xy, _SPACING)
    origin, nx, ny, X, Y = _frame(np.array([-0.5 * L - R - width, -width]),
                                  np.array([0.5 * L + R + width, 2 * R + width]), resolution)
    px = np.clip(X, -0.5 * L, 0.5 * L)
    dist = np.hypot(X - px, Y - R)  # to the spine
    free = np.abs(dist - R) <= 0.5 * width
    return _track(free, xy, resolution, origin, width=width, seed=0, kappa_limit=_car_turn_limit())


def square_room(width: float = 1.2, box: float = 0.3, *, start_before_corner: float = -0.2,
                resolution: float = 0.05) -> GeneratedTrack:
    """A ``width`` m hallway round a block in an 8 x 4.5 m room, square corners, a ``box`` m box against
    the bottom wall (0 for none); the world origin lies in the middle of the left corridor,
    ``start_before_corner`` m before it meets the bottom one (negative: inside the corner square), and
    the centerline is the extracted one (counter-clockwise, started there)."""
    w = float(width)
    if not 0.5 <= w <= 1.8 or not 0.0 <= box <= w - MIN_GAP:
        raise SupsafeError(f"square room: width {width} m needs 0.5..1.8 m and a box leaving {MIN_GAP} m")
    # outer walls (0, 0)-(8, 4.5) in room coordinates, shifted so that the world origin is at (0.5 w, w + d)
    shift = np.array([0.5 * w, w + float(start_before_corner)])
    lo, hi = -shift, np.array([8.0, 4.5]) - shift
    origin, nx, ny, X, Y = _frame(lo, hi, resolution)
    U, V = X + shift[0], Y + shift[1]  # room coordinates of the cell centres
    free = (U > 0) & (U < 8.0) & (V > 0) & (V < 4.5) & ~((U > w) & (U < 8.0 - w) & (V > w) & (V < 4.5 - w))
    if box > 0:
        free &= ~((U > 3.0) & (U < 3.0 + box) & (V < box))
    grid = OccupancyGrid(np.ascontiguousarray(free.astype(np.uint8)), resolution, origin)
    xy = extract_centerline(grid, start=(0.0, 0.0))[:, :2]
    return _track(free, xy, resolution, origin, width=w, seed=0, kappa_limit=_car_turn_limit())


# ---------------------------------------------------------------------------------------------
# the named set


#: Name -> factory of the narrow test tracks.
NARROW_TRACKS: dict[str, Callable[[], GeneratedTrack]] = {
    "narrow-0.7": lambda: narrow_loop(0.7, 22.0, seed=3),
    "narrow-0.9": lambda: narrow_loop(0.9, 25.0, seed=1),
    "narrow-1.2": lambda: narrow_loop(1.2, 30.0, seed=2),
    # Corridors of 1.2-1.6 m (a car turns a sharp 90-degree corner of a 1 m corridor with no room to
    # spare), narrowed by boxes to 0.75-0.8 m.
    "hallway-19": lambda: hallway_loop(
        19.0, (1.4, 1.2, 1.6, 1.3),
        (Box(1, 0.5, 0.6, 0.45), Box(2, 0.5, 0.8, 0.85, inner=True), Box(3, 0.5, 0.5, 0.5)),
    ),
    "hallway-64": lambda: hallway_loop(
        64.0, (1.6, 1.3, 1.5, 1.2),
        (Box(0, 0.15, 0.8, 0.8), Box(0, 0.8, 0.6, 0.85, inner=True), Box(1, 0.5, 0.5, 0.5),
         Box(2, 0.3, 1.0, 0.75), Box(2, 0.7, 0.6, 0.7, inner=True), Box(3, 0.6, 0.8, 0.45)),
        height=12.0,
    ),
    "hairpin-1.0": lambda: hairpin_loop(0.95, 1.0, 5.0),
    "hairpin-0.9": lambda: hairpin_loop(0.85, 0.9, 4.0),
    "hairpin-0.8": lambda: hairpin_loop(1.0, 0.8, 4.0),  # covered only by the choice's last candidates
    "room-1.2": lambda: square_room(1.2, 0.3),
}


def make_narrow_track(name: str) -> GeneratedTrack:
    """One of :data:`NARROW_TRACKS` by name."""
    try:
        factory = NARROW_TRACKS[name]
    except KeyError:
        raise SupsafeError(f"unknown narrow track {name!r}: use one of {', '.join(NARROW_TRACKS)}") from None
    return factory()


def write_narrow_tracks(out_dir: PathLike, names: Sequence[str] | None = None, *, force: bool = False) -> list:
    """Write the named narrow tracks (default: all) as ``out_dir/NAME.yaml`` + png + centerline csv;
    returns the yaml paths."""
    out = Path(os.fspath(out_dir))
    yamls = []
    for name in names if names is not None else list(NARROW_TRACKS):
        paths = write_track(make_narrow_track(name), out / name, force=force,
                            command=f"supsafe.track.narrow.make_narrow_track({name!r})")
        yamls.append(paths[0])
    return yamls
