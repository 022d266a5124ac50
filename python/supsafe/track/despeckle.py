"""Noise speckles: tiny isolated obstacle blobs in a map's free space, and their removal (``--despeckle``).

A SLAM map has blobs of one or two occupied pixels in the middle of a corridor where a laser return
was wrong. For the viability kernel every one of them is a wall: enough of them and no state is
viable (the robust kernel of a SLAM-like lab map with 40 speckles covers none of the centerline).
But a blob of a pixel or two may as well be a real thin obstacle, a chair or table leg, and the
supervisor knows only the map: removing one means driving into it. So removal is off by default,
the loader says when a map has such blobs (:func:`speckle_warning`), and ``--despeckle K`` (or the
map yaml's ``despeckle: K``) is the user saying "these are noise".

**What counts as a speckle.** An 8-connected blob of non-drivable cells of at most ``max_cells``
cells all of whose 8 neighbours are drivable: not attached to a wall (a wall pixel next to it would
be part of the blob, making it larger), not on the image border (beyond it nothing is known), not
next to unknown space (with ``unknown`` given: a blob holding an unknown cell is kept; without it,
unknown cells are simply non-drivable and so join the blob).

**Why a size and not a morphological opening.** An opening by a disc removes thin speckles but also
thins every wall and box down to what the disc fits in, and widens the corridor at every ragged wall
pixel: the track the kernel sees would not be the map. Removing whole components by their size
leaves every larger obstacle and every wall exactly as it was, cell for cell; the track is neither
shrunk nor widened anywhere else. (:mod:`~supsafe.track.centerline_extraction` uses the same blob
labelling, :func:`obstacle_blobs`, for its own, geometric, speckle rule: the centerline is not a
safety boundary, the kernel is.)
"""

from __future__ import annotations

from typing import Union

import numpy as np
from scipy import ndimage

from .._core import OccupancyGrid

__all__ = ["despeckle", "isolated_blobs", "obstacle_blobs", "speckle_warning"]

_EIGHT: np.ndarray = np.ones((3, 3), bool)

Cells = Union[np.ndarray, OccupancyGrid]


def obstacle_blobs(free: np.ndarray) -> tuple:
    """``(labels, count, border)`` of the 8-connected blobs of non-drivable cells of the bool mask
    ``free``: ``labels`` is padded by one cell on every side, the padding is non-drivable, so every
    blob touching the image edge is the one labelled ``border`` (the outer wall)."""
    blocked = np.pad(~np.asarray(free, dtype=bool), 1, constant_values=True)
    labels, count = ndimage.label(blocked, structure=_EIGHT)
    return labels, int(count), int(labels[0, 0])


def isolated_blobs(free: np.ndarray, max_cells: int, unknown: np.ndarray | None = None) -> np.ndarray:
    """Bool mask (the shape of ``free``) of the speckles (see the module docstring) of at most
    ``max_cells`` cells each."""
    free = np.asarray(free, dtype=bool)
    speckles = np.zeros(free.shape, bool)
    if max_cells <= 0 or free.size == 0:
        return speckles
    labels, count, border = obstacle_blobs(free)
    if count == 0:
        return speckles
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    small = sizes <= max_cells
    small[0] = False  # the drivable cells
    small[border] = False  # touches the image edge
    if unknown is not None:
        padded_unknown = np.pad(np.asarray(unknown, dtype=bool), 1)
        small[np.unique(labels[padded_unknown])] = False  # holds (so is next to) unknown space
    return small[labels][1:-1, 1:-1]


def despeckle(cells: Cells, max_cells: int, *, unknown: np.ndarray | None = None) -> tuple:
    """``(cleaned, removed)``: ``cells`` (a bool drivable mask, or an :class:`OccupancyGrid`) with its
    speckles of at most ``max_cells`` cells made drivable, and how many blobs that was. Every other
    cell is left as it was; ``max_cells`` 0 changes nothing."""
    if isinstance(cells, OccupancyGrid):
        free = np.asarray(cells.free_cells, dtype=bool)
        cleaned, removed = despeckle(free, max_cells, unknown=unknown)
        if not removed:
            return cells, 0
        return OccupancyGrid(np.ascontiguousarray(cleaned), cells.resolution, tuple(cells.origin)), removed
    free = np.asarray(cells, dtype=bool)
    speckles = isolated_blobs(free, max_cells, unknown)
    removed = int(ndimage.label(speckles, structure=_EIGHT)[1]) if speckles.any() else 0
    return free | speckles, removed


def speckle_warning(free: np.ndarray, max_cells: int, unknown: np.ndarray | None = None) -> str | None:
    """The one-line warning for a map whose speckles of at most ``max_cells`` cells are kept as walls,
    or None when it has none."""
    speckles = isolated_blobs(free, max_cells, unknown)
    if not speckles.any():
        return None
    count = int(ndimage.label(speckles, structure=_EIGHT)[1])
    return (f"{count} isolated blob{'s' if count != 1 else ''} of ≤ {max_cells} cells in the free space (SLAM noise, "
            f"or thin obstacles such as chair legs) are walls for the kernel; --despeckle {max_cells} treats "
            "them as noise (--despeckle 0: obstacles, without this warning)")
