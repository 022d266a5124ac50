"""An independent contact check: the car's rectangle against the map's occupied cells, in numpy.

The soak (:mod:`supsafe.safety.soak`) checks every physics step's pose with this code rather than
with the simulator's own collision test, so that a bug in one is not hidden by the same bug in the
other. It shares nothing with the C++ footprint test (which walks the rectangle's cells with the
distance field): here each pose is tested exactly against every cell of a window around it with the
separating-axis theorem — a square cell and the rotated rectangle overlap unless their projections
are apart on one of the four edge normals (the map's x and y, the car's heading and its normal).

Touching counts as contact (closed sets), and so does any part of the rectangle off the grid: the
check errs on the side of reporting a contact. A non-finite pose is a contact too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

__all__ = ["FootprintChecker"]

#: Poses checked per numpy batch (the near-wall ones expand to (n, window cells) arrays).
BATCH = 65536


class FootprintChecker:
    """Contact test of car poses against an occupancy grid.

    ``free`` is the (ny, nx) drivable mask (non-zero: free; row j = map y index, as in
    :class:`supsafe._core.OccupancyGrid`), ``resolution`` metres per cell, ``origin`` the map pose
    (x, y, yaw) of cell (0, 0)'s lower-left corner; ``length`` and ``width`` the car's rectangle [m],
    centred on the pose and aligned with its heading.
    """

    def __init__(self, free: Any, resolution: float, origin: Any, length: float, width: float) -> None:
        self.occupied = np.asarray(free) == 0
        if self.occupied.ndim != 2:
            raise ValueError(f"free must be a 2-D mask, got shape {self.occupied.shape}")
        self.resolution = float(resolution)
        ox, oy, oyaw = (float(v) for v in origin)
        self.origin = (ox, oy, oyaw)
        self.half_length = 0.5 * float(length)
        self.half_width = 0.5 * float(width)
        if not (self.resolution > 0 and self.half_length > 0 and self.half_width > 0):
            raise ValueError("resolution, length and width must be positive")
        # Cells within the rectangle's circumscribed circle around the pose's cell, plus one of slack.
        reach = math.hypot(self.half_length, self.half_width) / self.resolution
        k = int(math.ceil(reach)) + 1
        di, dj = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
        self._di = di.reshape(-1)
        self._dj = dj.reshape(-1)
        ny, nx = self.occupied.shape
        self._far = 2.0 * (max(nx, ny) + k) * self.resolution
        # Metres from each cell centre to the nearest occupied cell centre (scipy's EDT, not the
        # simulator's). A point in the cell is at least this minus a half-diagonal from that centre,
        # and a cell reaches a half-diagonal further: beyond the circumscribed radius plus both, clear.
        # The ring of blocked cells around the grid stands for "off the grid".
        ring = np.pad(self.occupied, 1, constant_values=True)
        self._clearance = distance_transform_edt(~ring)[1:-1, 1:-1] * self.resolution
        self._clear_above = math.hypot(self.half_length, self.half_width) + math.sqrt(2.0) * self.resolution

    @classmethod
    def for_map(cls, track_map, vehicle_params) -> FootprintChecker:
        """The checker of a :class:`~supsafe.track.maps.TrackMap` for a car of ``vehicle_params``
        (:class:`supsafe._core.VehicleParams`: its ``length`` and ``width``)."""
        grid = track_map.grid
        return cls(np.array(grid.free_cells), grid.resolution, grid.origin,
                   vehicle_params.length, vehicle_params.width)

    def contacts(self, poses: Any) -> np.ndarray:
        """(N,) bool: True where the car at pose (x, y, yaw) (rows of an (N, 3) array) touches an
        occupied cell or leaves the grid."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        out = np.empty(p.shape[0], dtype=bool)
        for start in range(0, p.shape[0], BATCH):
            out[start:start + BATCH] = self._contacts_batch(p[start:start + BATCH])
        return out

    def contact(self, x: float, y: float, yaw: float) -> bool:
        return bool(self.contacts(np.array([[x, y, yaw]]))[0])

    def _contacts_batch(self, p: np.ndarray) -> np.ndarray:
        finite = np.isfinite(p).all(axis=1)
        q = np.where(finite[:, None], p, 0.0)
        mx, my, th = self._to_map(q)
        i0 = np.floor(mx / self.resolution).astype(np.int64)
        j0 = np.floor(my / self.resolution).astype(np.int64)
        ny, nx = self.occupied.shape
        on_grid = (i0 >= 0) & (i0 < nx) & (j0 >= 0) & (j0 < ny)
        # Poses whose cell is far enough from every occupied cell cannot touch one: skip them.
        near = ~on_grid
        near[on_grid] = self._clearance[j0[on_grid], i0[on_grid]] <= self._clear_above
        hit = ~finite
        idx = np.nonzero(near & finite)[0]
        if idx.size:
            hit[idx] = self._exact(mx[idx], my[idx], th[idx], i0[idx], j0[idx])
        return hit

    def _to_map(self, q: np.ndarray) -> tuple:
        ox, oy, oyaw = self.origin
        c0, s0 = math.cos(oyaw), math.sin(oyaw)
        dx, dy = q[:, 0] - ox, q[:, 1] - oy
        # A pose far off the grid stays off it when clamped, and its cell index stays in int64.
        far = self._far
        mx = np.clip(c0 * dx + s0 * dy, -far, far)
        my = np.clip(-s0 * dx + c0 * dy, -far, far)
        return mx, my, q[:, 2] - oyaw

    def _exact(self, mx, my, th, i0, j0) -> np.ndarray:
        """Separating-axis test of each pose against the blocked cells of its window."""
        r = self.resolution
        i = i0[:, None] + self._di[None, :]
        j = j0[:, None] + self._dj[None, :]
        ny, nx = self.occupied.shape
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        blocked = ~inside
        blocked[inside] = self.occupied[j[inside], i[inside]]
        pose, cell = np.nonzero(blocked)
        if pose.size == 0:
            return np.zeros(mx.shape[0], dtype=bool)
        ct, st = np.cos(th[pose]), np.sin(th[pose])
        # Cell centre relative to the car's centre, map axes then the car's axes.
        ddx = (i[pose, cell] + 0.5) * r - mx[pose]
        ddy = (j[pose, cell] + 0.5) * r - my[pose]
        hl, hw, hc = self.half_length, self.half_width, 0.5 * r
        act, ast = np.abs(ct), np.abs(st)
        overlap = (np.abs(ddx) <= act * hl + ast * hw + hc) & (np.abs(ddy) <= ast * hl + act * hw + hc)
        cell_reach = hc * (act + ast)  # the cell's half extent along the car's axes
        overlap &= np.abs(ddx * ct + ddy * st) <= hl + cell_reach
        overlap &= np.abs(-ddx * st + ddy * ct) <= hw + cell_reach
        return np.bincount(pose[overlap], minlength=mx.shape[0]) > 0
