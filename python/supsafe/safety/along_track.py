"""The viability kernel sliced along the track: at each cell of the track, how many of the kernel's
steering bins are safe when the car heads the way the track goes there.

A world-heading slice (``supsafe kernel show``) shows each direction of travel on its own; a car on
the track heads along it, so one picture of "safe at the local track direction" shows where on the
track the kernel is thin. Per cell whose centre lies on a free map cell inside the track band (the
centerline's half-widths, one cell of slack):

* the track direction is that of the centerline segment the cell centre projects onto;
* the heading bin is the one nearest it (bins centred on h·2π/headings plus the map origin's yaw);
* ``fraction`` is the share of steering bins safe at that heading bin, ``any_safe`` whether one is.

Only ``kernel.steer_bins`` and ``kernel.safe_array(steer_bin=s, crop=True)`` are read; any extra
trailing axes of that array (more bins per steering bin) count as bins too, so the share is over
whatever bins the kernel has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._core import ViabilityKernel
from ..errors import SupsafeError
from ..track.maps import TrackMap, missing_centerline_hint

__all__ = ["AlongTrack", "kernel_along_track"]


@dataclass(frozen=True)
class AlongTrack:
    """The kernel at the track direction, for the track's cells (kernel cell indices ``i``, ``j``)."""

    i: np.ndarray  #: int [n]: kernel cell index along the map's x
    j: np.ndarray  #: int [n]: kernel cell index along the map's y
    arc_length: np.ndarray  #: float [n]: centerline arc length the cell centre projects onto [m]
    heading_bin: np.ndarray  #: int [n]: the heading bin nearest the track direction there
    fraction: np.ndarray  #: float [n]: safe bins / bins at that heading bin, in [0, 1]
    bins: int  #: bins the fraction is over (steering bins, times any extra bins)
    cell_size: float
    origin: tuple  #: (x, y, yaw) of kernel cell (0, 0)'s lower-left corner (the map origin)
    shape: tuple  #: (nx, ny) of the kernel grid
    track_length: float  #: the centerline's closed length [m]
    xy: np.ndarray = field(repr=False)  #: float [n, 2]: world x, y of each cell centre

    @property
    def any_safe(self) -> np.ndarray:
        """bool [n]: some bin is safe at the track direction."""
        return self.fraction > 0.0

    def image(self) -> np.ndarray:
        """float [nx, ny]: ``fraction`` per kernel cell, NaN off the track ([0, 0] at the map origin)."""
        img = np.full(self.shape, np.nan)
        img[self.i, self.j] = self.fraction
        return img

    def profile(self, bin_m: float = 0.5) -> dict:
        """Along the centerline, per arc-length bin of about ``bin_m`` metres: ``s`` (bin centres),
        ``edges``, ``mean_fraction`` (over the bin's track cells; NaN without any), ``safe_width`` and
        ``track_width`` (area of the cells with a safe bin / of all track cells, over the bin's
        length: metres of the track's width)."""
        n_bins = max(1, int(round(self.track_length / bin_m)))
        edges = np.linspace(0.0, self.track_length, n_bins + 1)
        which = np.clip(np.searchsorted(edges, self.arc_length, side="right") - 1, 0, n_bins - 1)
        cells = np.bincount(which, minlength=n_bins).astype(float)
        safe = np.bincount(which, weights=self.any_safe.astype(float), minlength=n_bins)
        total = np.bincount(which, weights=self.fraction, minlength=n_bins)
        area = self.cell_size ** 2
        length = np.diff(edges)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(cells > 0, total / np.maximum(cells, 1), np.nan)
        return {
            "s": 0.5 * (edges[:-1] + edges[1:]),
            "edges": edges,
            "mean_fraction": mean,
            "safe_width": safe * area / length,
            "track_width": cells * area / length,
        }

    def thinnest(self, bin_m: float = 0.5) -> dict:
        """The arc-length bin with the least safe width: ``s``, ``x``, ``y`` (the centerline-nearest
        cell of it), ``safe_width`` and ``track_width`` [m]."""
        prof = self.profile(bin_m)
        occupied = prof["track_width"] > 0
        if not occupied.any():
            raise SupsafeError("the kernel slice has no track cell")
        k = int(np.flatnonzero(occupied)[np.argmin(prof["safe_width"][occupied])])
        lo, hi = prof["edges"][k], prof["edges"][k + 1]
        inside = np.flatnonzero((self.arc_length >= lo) & (self.arc_length <= hi))
        mid = inside[np.argmin(np.abs(self.arc_length[inside] - prof["s"][k]))] if len(inside) else 0
        return {"s": float(prof["s"][k]), "x": float(self.xy[mid, 0]), "y": float(self.xy[mid, 1]),
                "safe_width": float(prof["safe_width"][k]), "track_width": float(prof["track_width"][k])}


def kernel_along_track(kernel: ViabilityKernel, track_map: TrackMap) -> AlongTrack:
    """The kernel at the local track direction, per cell of the track (see the module docstring).
    Raises SupsafeError when the kernel was built for another map or the map has no centerline."""
    if kernel.map_hash != track_map.grid.hash:
        raise SupsafeError(f"kernel_along_track: the kernel was not built for map '{track_map.name}'")
    centerline = track_map.centerline
    if centerline is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: the kernel cannot be sliced along it; "
                           + missing_centerline_hint(track_map.yaml_path))
    nx, ny, cs = int(kernel.nx), int(kernel.ny), float(kernel.cell_size)
    ox, oy, yaw = (float(v) for v in kernel.origin)

    # Kernel cells whose centre lies on a free map cell (both grids are axis-aligned in the map frame).
    grid = track_map.grid
    free = np.asarray(grid.free_cells, dtype=bool)  # [ny_map, nx_map]
    col = np.floor((np.arange(nx) + 0.5) * cs / grid.resolution).astype(np.int64)
    row = np.floor((np.arange(ny) + 0.5) * cs / grid.resolution).astype(np.int64)
    col_ok, row_ok = col < free.shape[1], row < free.shape[0]
    on_free: np.ndarray = np.zeros((nx, ny), dtype=bool)
    on_free[np.ix_(col_ok, row_ok)] = free[np.ix_(row[row_ok], col[col_ok])].T
    ci, cj = np.nonzero(on_free)

    mx, my = (ci + 0.5) * cs, (cj + 0.5) * cs
    c, s = math.cos(yaw), math.sin(yaw)
    xy = np.column_stack([ox + c * mx - s * my, oy + s * mx + c * my])
    arc, lateral, seg = (np.asarray(a) for a in centerline.project_many(xy))
    pts = np.asarray(centerline.points, dtype=float)
    nxt = np.roll(pts, -1, axis=0)
    seg_heading = np.arctan2(nxt[:, 1] - pts[:, 1], nxt[:, 0] - pts[:, 0])

    widths = np.asarray(centerline.half_widths, dtype=float)  # (right, left) per point
    keep: np.ndarray = np.ones(len(ci), dtype=bool)
    if len(widths) == len(pts):
        after = (seg + 1) % len(pts)
        right = np.maximum(widths[seg, 0], widths[after, 0]) + cs
        left = np.maximum(widths[seg, 1], widths[after, 1]) + cs
        keep = (lateral >= -right) & (lateral <= left)
    ci, cj, arc, xy, heading = ci[keep], cj[keep], arc[keep], xy[keep], seg_heading[seg[keep]]

    headings = int(kernel.headings)
    h = np.rint((heading - yaw) / (2.0 * math.pi / headings)).astype(np.int64) % headings

    safe_count = np.zeros(len(ci))
    bins = 0
    i0, j0, bw, bh = (int(v) for v in kernel.bbox)
    inside = (ci >= i0) & (ci < i0 + bw) & (cj >= j0) & (cj < j0 + bh)
    for steer_bin in range(int(kernel.steer_bins)):
        if bw and bh:
            per = np.asarray(kernel.safe_array(steer_bin=steer_bin, crop=True))
            per = per.reshape(per.shape[0], per.shape[1], headings, -1)
            vals = per[ci[inside] - i0, cj[inside] - j0, h[inside]]  # [n_inside, extra bins]
            safe_count[inside] += vals.sum(axis=1)
            bins += per.shape[3]
        else:  # an empty kernel: nothing is safe anywhere
            bins += 1
    fraction = safe_count / max(bins, 1)
    return AlongTrack(i=ci, j=cj, arc_length=arc, heading_bin=h, fraction=fraction, bins=bins, cell_size=cs,
                      origin=(ox, oy, yaw), shape=(nx, ny), track_length=float(centerline.length), xy=xy)
