"""A map's fitness as a track (``supsafe map check``): what a user should know before a kernel build.

:func:`check_map` loads a map (or takes a loaded one) and reports its centerline length, the
narrowest passage and the tightest curve (with where they are, in map coordinates), the unknown
area, whether the centerline closes, free space touching the image border, and warnings (SLAM grey
made drivable by the thresholds and unknown yaml keys, as :func:`~supsafe.track.maps.map_warnings`
words them for ``load_map``; a centerline outside the free space or not closing, by the figures of
:mod:`~supsafe.track.centerline_checks`, which refuses such a centerline before a kernel build). The
centerline is the map's csv when it has one, else the extracted one (``centerline_source``); the
widths are always measured from the map. :func:`write_check_png` draws the map with the centerline,
its widths and the two marked spots.
"""

from __future__ import annotations

import math
import os
import warnings as warnings_module
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np
import yaml

from .._core import KernelParams
from ..errors import SupsafeError, SupsafeWarning
from .centerline_checks import closure
from .centerline_extraction import centerline_widths, extract_centerline
from .maps import TrackMap, load_map

__all__ = ["MapReport", "car_width", "check_map", "smallest_turning_radius", "tightest_curve", "write_check_png"]

PathLike = Union[str, "os.PathLike[str]"]

_CURVE_BASE = 0.5  # [m] half-chord of the three-point curvature: pixel steps are not curves


def smallest_turning_radius(params: KernelParams | None = None) -> float:
    """Radius [m] of the tightest circle the car's centre can drive in the kernel's model: kinematic,
    at the kernel's largest steering mode (``max_steer``; the robust profile's 0.4 rad by default)."""
    params = params if params is not None else KernelParams.robust()
    v = params.vehicle
    rear = (v.lf + v.lr) / math.tan(params.max_steer)  # rear axle's radius: the turn centre is on its line
    return math.hypot(rear, v.lr)


def car_width(params: KernelParams | None = None) -> float:
    """The car's body width [m] in the kernel's vehicle model: a passage narrower than this (wall to
    wall across the centerline) lets no car through."""
    params = params if params is not None else KernelParams.robust()
    return float(params.vehicle.width)


@dataclass
class MapReport:
    """What :func:`check_map` found. Positions are world (map-frame) coordinates [m]."""

    name: str
    yaml_path: Path
    size_cells: tuple  #: (nx, ny)
    resolution: float
    centerline_source: str  #: "file" or "extracted"
    length: float  #: closed centerline length [m]
    closes: bool  #: the centerline's last point joins its first (and not across a wall)
    closing_gap: float  #: [m] from the last point to the first
    narrowest: tuple  #: (width [m], x, y): smallest w_right + w_left
    tightest: tuple  #: (radius [m], x, y)
    unknown_fraction: float  #: cells neither free nor occupied
    border_free_cells: int  #: free cells on the image's edge
    centerline: np.ndarray = field(repr=False)  #: (N, 4) with widths measured from the map
    warnings: list = field(default_factory=list)
    track_map: TrackMap | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """The figures as plain json-able values."""
        return {
            "name": self.name,
            "yaml": str(self.yaml_path),
            "size_cells": list(self.size_cells),
            "resolution": self.resolution,
            "centerline_source": self.centerline_source,
            "length_m": round(self.length, 3),
            "closes": self.closes,
            "closing_gap_m": round(self.closing_gap, 3),
            "narrowest": {"width_m": round(self.narrowest[0], 3), "x": round(self.narrowest[1], 3),
                          "y": round(self.narrowest[2], 3)},
            "tightest_curve": {"radius_m": round(self.tightest[0], 3), "x": round(self.tightest[1], 3),
                               "y": round(self.tightest[2], 3)},
            "car_turning_radius_m": round(smallest_turning_radius(), 3),
            "unknown_fraction": round(self.unknown_fraction, 4),
            "border_free_cells": self.border_free_cells,
            "warnings": list(self.warnings),
        }

    def lines(self) -> list:
        """Human-readable report, one fact a line."""
        nx, ny = self.size_cells
        w, wx, wy = self.narrowest
        r, rx, ry = self.tightest
        out = [
            f"map            {self.name} ({self.yaml_path})",
            f"size           {nx} x {ny} cells at {self.resolution:g} m",
            f"centerline     {self.centerline_source}, {len(self.centerline)} points, {self.length:.2f} m, "
            + ("closes" if self.closes else f"does NOT close (gap {self.closing_gap:.2f} m)"),
            f"narrowest      {w:.2f} m wide at ({wx:.2f}, {wy:.2f})",
            f"tightest curve radius {r:.2f} m at ({rx:.2f}, {ry:.2f}); the car turns no tighter than "
            f"{smallest_turning_radius():.2f} m",
            f"unknown area   {100.0 * self.unknown_fraction:.1f} % of the cells",
            f"image border   {self.border_free_cells} free cells on the edge",
        ]
        out += [f"warning        {w}" for w in self.warnings] or ["warnings       none"]
        return out


def _raw_yaml(path: Path) -> dict:
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return {}  # load_map has already accepted it; the checks below then only use defaults
    return meta if isinstance(meta, dict) else {}


def _occupied_and_unknown(track_map: TrackMap, meta: dict) -> tuple:
    """(occupied, unknown) bool masks in image orientation, by map_server's rules (see track.maps)."""
    v = np.asarray(track_map.image)
    free = np.asarray(track_map.free)[::-1]
    occ_t = float(meta.get("occupied_thresh", 0.65))
    if meta.get("mode", "trinary") == "raw":
        occupied = (v <= 100) & (v / 100.0 > occ_t)
    else:
        p = v / 255.0 if meta.get("negate", 0) else (255.0 - v) / 255.0
        occupied = p > occ_t
    return occupied, ~free & ~occupied


def _curvature(xy: np.ndarray, spacing: float) -> np.ndarray:
    """|curvature| of a closed, evenly spaced line by circles through points ±_CURVE_BASE apart."""
    k = max(1, int(round(_CURVE_BASE / max(spacing, 1e-9))))
    a, b, c = np.roll(xy, k, axis=0), xy, np.roll(xy, -k, axis=0)
    ab, bc, ca = np.hypot(*(b - a).T), np.hypot(*(c - b).T), np.hypot(*(a - c).T)
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    return 2.0 * np.abs(cross) / np.maximum(ab * bc * ca, 1e-12)


def tightest_curve(xy: np.ndarray) -> tuple:
    """``(radius [m], x, y)`` of the tightest curve of the closed line ``xy`` ((N, >=2), driving order),
    measured by circles through points ±0.5 m apart (pixel steps are not curves); inf where straight."""
    even = _resample_closed(np.asarray(xy, dtype=np.float64)[:, :2], 0.1)
    kappa = _curvature(even, 0.1)
    j = int(np.argmax(kappa))
    return (float(1.0 / kappa[j]) if kappa[j] > 0 else math.inf, float(even[j, 0]), float(even[j, 1]))


def _resample_closed(xy: np.ndarray, spacing: float) -> np.ndarray:
    closed = np.vstack([xy, xy[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    n = max(8, int(round(s[-1] / spacing)))
    t = np.arange(n) * s[-1] / n
    return np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])


def check_map(track_map: TrackMap | PathLike, *, clockwise: bool = False, despeckle: int | None = None) -> MapReport:
    """Check a map (a :class:`TrackMap`, a yaml path or a shipped map's name, loaded with load_map's
    ``despeckle``); see the module docstring.
    Raises :class:`SupsafeError` only when no centerline can be had (none in a csv, none extractable)."""
    if isinstance(track_map, TrackMap):
        m = track_map
    else:
        with warnings_module.catch_warnings():  # the report lists them: not twice
            warnings_module.simplefilter("ignore", SupsafeWarning)
            m = load_map(track_map, despeckle=despeckle)
    meta = _raw_yaml(m.yaml_path)
    warnings = list(m.warnings)
    free_img = np.asarray(m.free)[::-1]
    occupied, unknown = _occupied_and_unknown(m, meta)
    border = np.concatenate([free_img[0], free_img[-1], free_img[1:-1, 0], free_img[1:-1, -1]])
    border_free = int(np.count_nonzero(border))
    if border_free:
        warnings.append(f"free space touches the image border at {border_free} cells: the edge is taken as a wall")

    if m.centerline_array is not None:
        source, xy = "file", m.centerline_array[:, :2]
    else:
        source, xy = "extracted", extract_centerline(m, clockwise=clockwise)[:, :2]
    closes, closing_gap, across_wall = closure(m.grid, xy)
    if not closes:
        warnings.append(
            f"the centerline does not close: {closing_gap:.2f} m from its last point to its first"
            + (", across a wall" if across_wall else "")
            + " (a corridor, not a loop?)"
        )
    widths = centerline_widths(m, xy)
    outside = int(np.count_nonzero(widths.sum(axis=1) == 0.0))  # noise speckles removed, unlike outside_free
    if outside:
        yaw = m.origin[2]
        warnings.append(
            f"{outside} of {len(xy)} centerline points lie outside the free space: is the csv in the map's frame"
            + (f" (origin yaw {yaw:g} rad)?" if yaw else "?")
        )
    total = widths.sum(axis=1)
    k = int(np.argmin(np.where(total > 0, total, np.inf))) if (total > 0).any() else 0
    car = car_width()
    if 0.0 < total[k] < car:
        warnings.append(
            f"the narrowest passage, {total[k]:.2f} m at ({xy[k, 0]:.2f}, {xy[k, 1]:.2f}), is narrower than the car "
            f"({car:.2f} m wide): the car does not get through there unless the map is wrong (a box, or SLAM noise: "
            "see --despeckle)"
        )
    length = float(np.hypot(*np.diff(np.vstack([xy, xy[:1]]), axis=0).T).sum())
    return MapReport(
        name=m.name,
        yaml_path=m.yaml_path,
        size_cells=(m.grid.nx, m.grid.ny),
        resolution=m.resolution,
        centerline_source=source,
        length=length,
        closes=bool(closes),
        closing_gap=closing_gap,
        narrowest=(float(total[k]), float(xy[k, 0]), float(xy[k, 1])),
        tightest=tightest_curve(xy),
        unknown_fraction=float(np.count_nonzero(unknown)) / unknown.size,
        border_free_cells=border_free,
        warnings=warnings,
        centerline=np.column_stack([xy, widths]),
        track_map=m,
    )


def check_png_coordinates(xy: np.ndarray, origin: tuple) -> np.ndarray:
    """World points -> the axes of :func:`write_check_png`: the image's axes through the origin, in
    metres; with no yaw in the origin that is the world frame itself."""
    ox, oy, yaw = origin
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.atleast_2d(np.asarray(xy, dtype=float)) - [ox, oy]
    return np.column_stack([ox + c * d[:, 0] + s * d[:, 1], oy - s * d[:, 0] + c * d[:, 1]])


def write_check_png(report: MapReport, path: PathLike) -> Path:
    """A PNG of the map with the centerline, its two width bounds, the start and driving direction, the
    narrowest passage and the tightest curve. The axes are world metres (the coordinates the report
    prints) when the origin has no yaw, as in every other figure; with a yaw they are the image's
    axes, rotated about the origin, so the image stays upright."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = report.track_map
    if m is None:
        raise SupsafeError("write_check_png: the report holds no map")
    ox, oy, yaw = m.origin

    def to_map(xy: np.ndarray) -> np.ndarray:
        return check_png_coordinates(xy, m.origin)

    cl = report.centerline
    xy = cl[:, :2]
    tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-12)[:, None]
    left = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    h, w = m.image.shape
    fig_w = 10.0
    fig, ax = plt.subplots(figsize=(fig_w, max(3.0, fig_w * h / w)), dpi=120)
    ax.imshow(m.image, cmap="gray", vmin=0, vmax=255, extent=(ox, ox + w * m.resolution, oy, oy + h * m.resolution),
              interpolation="nearest")
    for side, sign, colour in ((cl[:, 3], 1.0, "tab:blue"), (cl[:, 2], -1.0, "tab:orange")):
        bound = to_map(xy + sign * side[:, None] * left)
        ax.plot(*np.vstack([bound, bound[:1]]).T, color=colour, lw=0.6,
                label="left width" if sign > 0 else "right width")
    line = to_map(xy)
    ax.plot(*np.vstack([line, line[:1]]).T, color="tab:red", lw=0.9, label=f"centerline ({report.centerline_source})")
    step = max(1, len(line) // 40)
    ax.quiver(line[::step, 0], line[::step, 1], *(to_map(xy[::step] + tangent[::step]) - line[::step]).T,
              color="tab:red", scale=40, width=0.002)
    ax.plot(*line[0], "o", color="lime", ms=6, label="start")
    nx_, ny_ = to_map(np.array(report.narrowest[1:]))[0]
    tx, ty = to_map(np.array(report.tightest[1:]))[0]
    ax.plot(nx_, ny_, "s", mfc="none", mec="magenta", ms=12, mew=1.5, label=f"narrowest {report.narrowest[0]:.2f} m")
    ax.plot(tx, ty, "D", mfc="none", mec="cyan", ms=12, mew=1.5, label=f"tightest r {report.tightest[0]:.2f} m")
    ax.set_xlabel("x [m]" + (f" along the image, rotated by the origin's yaw {yaw:g} rad" if yaw else ""))
    ax.set_ylabel("y [m]" + (" along the image" if yaw else ""))
    ax.set_title(f"{report.name}: {report.length:.1f} m, {'closed' if report.closes else 'NOT closed'}, "
                 f"{len(report.warnings)} warning(s)")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
