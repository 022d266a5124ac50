"""Top-view frames of a car on a track (numpy RGB, drawn with Pillow): the map, the centerline, the
driven trajectory, the observed LiDAR beams, the car's footprint and, when a viability kernel is
attached, the kernel's slice at the car's heading around the car (green: safe for some steering).
"human" mode shows the frames in a matplotlib window where a display exists."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from ..errors import SupsafeError

__all__ = ["Renderer", "display_available", "kernel_slice"]

_FREE = (236, 236, 236)
_WALL = (40, 40, 48)
_CENTERLINE = (150, 180, 230)
_TRAJECTORY = (240, 140, 30)
_RAY = (220, 40, 40)
_CAR = (30, 80, 200)
_SAFE = np.array((60, 190, 90), dtype=np.float64)
_UNSAFE = np.array((235, 120, 120), dtype=np.float64)
_MAX_SIDE = 800          # frame size cap [px]
_KERNEL_WINDOW = 8.0     # side of the square drawn around the car [m]


def display_available() -> bool:
    """Whether a window can be opened (a display and an interactive matplotlib backend)."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if os.name != "nt" and sys.platform != "darwin" and not has_display:
        return False
    backend = os.environ.get("MPLBACKEND", "").lower()
    return backend not in ("agg", "pdf", "ps", "svg", "cairo", "template")


def kernel_slice(kernel: Any, xs: np.ndarray, ys: np.ndarray, yaw: float) -> np.ndarray:
    """Safety of poses (xs[k], ys[k], yaw) under ``kernel`` (see F1TenthEnv.attach_kernel) as bools."""
    xs = np.asarray(xs, dtype=np.float64).reshape(-1)
    ys = np.asarray(ys, dtype=np.float64).reshape(-1)
    if hasattr(kernel, "is_safe_many"):
        poses = np.column_stack([xs, ys, np.full(xs.shape, float(yaw))])
        return np.asarray(kernel.is_safe_many(poses), dtype=bool)
    if hasattr(kernel, "is_safe"):
        return np.fromiter((bool(kernel.is_safe(x, y, yaw)) for x, y in zip(xs, ys)), dtype=bool, count=xs.size)
    safe = np.asarray(kernel.safe)
    if safe.ndim != 3:
        raise SupsafeError(f"kernel.safe must be a [nx, ny, n_headings] array, got shape {safe.shape}")
    origin = getattr(kernel, "origin", (0.0, 0.0))
    cell = float(getattr(kernel, "cell_size", getattr(kernel, "resolution", 0.025)))
    nx, ny, nh = safe.shape
    i = np.floor((xs - origin[0]) / cell).astype(np.int64)
    j = np.floor((ys - origin[1]) / cell).astype(np.int64)
    h = int(math.floor((yaw % (2 * math.pi)) / (2 * math.pi) * nh + 0.5)) % nh
    inside = (i >= 0) & (j >= 0) & (i < nx) & (j < ny)
    out = np.zeros(xs.shape, dtype=bool)
    out[inside] = safe[i[inside], j[inside], h].astype(bool)
    return out


class Renderer:
    """Draws frames of one track; the static layer is drawn once."""

    def __init__(self, track_map, human: bool = False) -> None:
        self.track_map = track_map
        grid = track_map.grid
        self._res = float(grid.resolution)
        self._origin = tuple(float(v) for v in grid.origin)
        self._ny, self._nx = grid.shape
        self._scale = min(_MAX_SIDE / max(self._nx, self._ny), 4.0)  # pixels per cell
        w, h = max(1, round(self._nx * self._scale)), max(1, round(self._ny * self._scale))
        free = np.asarray(grid.free_cells, dtype=bool)[::-1]  # row 0 of the image = top
        rgb = np.where(free[..., None], np.array(_FREE, np.uint8), np.array(_WALL, np.uint8)).astype(np.uint8)
        # Pillow's stub names the filter only as Image.Resampling.NEAREST (Pillow >= 9.1; our floor is 9.0).
        base = Image.fromarray(rgb, "RGB").resize((w, h), Image.NEAREST)  # type: ignore[attr-defined]
        draw = ImageDraw.Draw(base)
        cl = track_map.centerline_array
        if cl is not None and len(cl) > 1:
            pts = [self._px(x, y) for x, y in cl[:, :2]]
            draw.line(pts + [pts[0]], fill=_CENTERLINE, width=1)
        self._base = base
        self._human = human
        self._fig: Any = None  # matplotlib's Figure and Axes once a window is open (imported only then)
        self._ax: Any = None
        self._im: Any = None
        if human:
            self._open_window()

    # world -> image pixel
    def _px(self, x: float, y: float) -> tuple:
        ox, oy, oyaw = self._origin
        dx, dy = x - ox, y - oy
        c, s = math.cos(oyaw), math.sin(oyaw)
        mx, my = dx * c + dy * s, -dx * s + dy * c
        return (mx / self._res * self._scale, (self._ny - my / self._res) * self._scale)

    def draw(self, state: Sequence[float], vehicle_params, scan: Sequence[float], beam_angles: Sequence[float],
             trajectory: Sequence[tuple] = (), kernel: Any = None) -> np.ndarray:
        """RGB frame (H, W, 3) uint8."""
        x, y, yaw = float(state[0]), float(state[1]), float(state[4])
        img = self._base.copy()
        if kernel is not None:
            self._draw_kernel(img, kernel, x, y, yaw)
        draw = ImageDraw.Draw(img)
        if len(trajectory) > 1:
            draw.line([self._px(px, py) for px, py in trajectory], fill=_TRAJECTORY, width=2)
        p0 = self._px(x, y)
        for r, a in zip(scan, beam_angles):
            if np.isfinite(r):
                draw.line([p0, self._px(x + r * math.cos(yaw + a), y + r * math.sin(yaw + a))], fill=_RAY, width=1)
        hl, hw = vehicle_params.length / 2, vehicle_params.width / 2
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(x + c * u - s * v, y + s * u + c * v) for u, v in ((hl, hw), (hl, -hw), (-hl, -hw), (-hl, hw))]
        draw.polygon([self._px(*q) for q in corners], fill=_CAR)
        draw.line([p0, self._px(x + c * hl, y + s * hl)], fill=(255, 255, 255), width=1)
        return np.asarray(img, dtype=np.uint8)

    def _draw_kernel(self, img: Image.Image, kernel: Any, x: float, y: float, yaw: float) -> None:
        # Sample the kernel at every image pixel of a window around the car; blend its colour in.
        half = _KERNEL_WINDOW / 2
        xs0, ys0 = self._px(x - half, y + half)
        xs1, ys1 = self._px(x + half, y - half)
        W, H = img.size
        c0, c1 = max(0, int(min(xs0, xs1))), min(W, int(math.ceil(max(xs0, xs1))))
        r0, r1 = max(0, int(min(ys0, ys1))), min(H, int(math.ceil(max(ys0, ys1))))
        if c1 <= c0 or r1 <= r0:
            return
        cols, rows = np.meshgrid(np.arange(c0, c1) + 0.5, np.arange(r0, r1) + 0.5)
        ox, oy, oyaw = self._origin
        mx = cols / self._scale * self._res
        my = (self._ny - rows / self._scale) * self._res
        c, s = math.cos(oyaw), math.sin(oyaw)
        wx, wy = ox + mx * c - my * s, oy + mx * s + my * c
        safe = kernel_slice(kernel, wx, wy, yaw).reshape(rows.shape)
        free = np.asarray(self.track_map.grid.free_cells, dtype=bool)
        gi = np.clip((mx / self._res).astype(np.int64), 0, self._nx - 1)
        gj = np.clip((my / self._res).astype(np.int64), 0, self._ny - 1)
        on_track = free[gj, gi]
        arr = np.asarray(img, dtype=np.float64).copy()
        patch = arr[r0:r1, c0:c1]
        colour = np.where(safe[..., None], _SAFE, _UNSAFE)
        blend = on_track[..., None]
        patch[:] = np.where(blend, 0.45 * patch + 0.55 * colour, patch)
        img.paste(Image.fromarray(arr.astype(np.uint8), "RGB"))

    # ---- human mode ---------------------------------------------------------------------------

    def _open_window(self) -> None:
        if not display_available():
            raise SupsafeError("render_mode='human' needs a display; use render_mode='rgb_array'")
        import matplotlib.pyplot as plt

        plt.ion()
        self._fig, self._ax = plt.subplots()
        self._ax.set_axis_off()
        self._im = None

    def show(self, frame: np.ndarray, pause: float) -> None:
        import matplotlib.pyplot as plt

        if self._fig is None:
            return
        if self._im is None:
            self._im = self._ax.imshow(frame)
        else:
            self._im.set_data(frame)
        plt.pause(max(pause, 1e-3))

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
