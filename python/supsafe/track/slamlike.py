"""SLAM-like test maps: what slam_toolbox or cartographer would save for a track, made from a known one.

A real lab map has no centerline, grey (205) unknown space behind the walls, walls a few pixels thick
and ragged, noise speckles where a laser return was wrong and boxes or chairs in the corridor. These
maps have all of that, on a track whose true centerline is known, so a pipeline (centerline
extraction, the kernel build, training) can be tested end to end on something like a real map:

- every cell within a random 1-3 px of the free space is a wall (0), everything further out unknown (205);
- the free space's edge is eaten by up to ``ragged_px`` pixels in random places (a ragged wall);
- ``speckles`` blobs of 1-2 px of wall lie in the corridor, at least ``speckle_clearance`` m from a wall;
- a ``box_size`` m box (a 1 px wall outline, unknown inside) stands ``box_offset`` m left of the centerline
  at a random point of it, leaving the wider passage on its right;
- free cells are 254, as map_saver writes them; no centerline file is written.

``write_slamlike`` saves ``NAME.yaml`` + ``NAME.pgm`` (binary P5 as map_saver writes it, or plain P2)
or ``NAME.png``, with map_saver's thresholds (occupied 0.65, free 0.196: grey 205 is *unknown*).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np
from PIL import Image
from scipy import ndimage

from ..errors import SupsafeError
from .generator import GeneratedTrack
from .maps import TrackMap

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "SlamLikeMap",
    "make_slamlike",
    "slamlike_from_generated",
    "slamlike_from_map",
    "write_slamlike",
]

PathLike = Union[str, "os.PathLike[str]"]

FREE, UNKNOWN, OCCUPIED = 254, 205, 0  #: map_saver's trinary pixel values
_IMAGE_FORMATS = ("P5", "P2", "png")


@dataclass(frozen=True)
class SlamLikeMap:
    """A SLAM-like map: ``image`` uint8 as stored (row 0 = top), in the frame of the track it came from."""

    image: np.ndarray
    resolution: float
    origin: tuple  #: (x, y, yaw) of the bottom-left pixel corner
    speckles: np.ndarray  #: bool, image orientation: the noise cells (not walls)
    box_center: tuple | None  #: world (x, y) of the box, or None
    box_size: float


def _smooth_field(rng: np.random.Generator, shape: tuple, sigma: float) -> np.ndarray:
    """A smooth random field with values spread evenly over [0, 1)."""
    field = ndimage.gaussian_filter(rng.standard_normal(shape), sigma)
    ranks = np.argsort(np.argsort(field, axis=None))
    return (ranks / field.size).reshape(shape)


def _world_to_image(xy: np.ndarray, resolution: float, origin: tuple, height: int) -> np.ndarray:
    """(column, row) of world points in the stored image (row 0 = top; integers at pixel centres)."""
    ox, oy, yaw = origin
    dx, dy = xy[:, 0] - ox, xy[:, 1] - oy
    c, s = math.cos(yaw), math.sin(yaw)
    col = (c * dx + s * dy) / resolution - 0.5
    row_from_bottom = (-s * dx + c * dy) / resolution - 0.5
    return np.column_stack([col, height - 1 - row_from_bottom])


def make_slamlike(
    free: np.ndarray,
    resolution: float,
    origin: tuple,
    centerline: np.ndarray | None = None,
    *,
    seed: int = 0,
    ragged_px: int = 2,
    speckles: int = 40,
    speckle_clearance: float = 0.3,
    box_size: float = 0.4,
    box_offset: float = 0.35,
) -> SlamLikeMap:
    """A SLAM-like map of the drivable mask ``free`` (bool, image orientation: row 0 = top). The box
    needs ``centerline`` ((N, >=2) x, y in driving order); ``box_size=0`` or no centerline: no box."""
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2 or not free.any():
        raise SupsafeError("make_slamlike: free must be a 2-d mask with some free cells")
    rng = np.random.default_rng(seed)
    h, w = free.shape
    outside = ndimage.distance_transform_edt(~free)  # px from each blocked cell to the free space
    inside = ndimage.distance_transform_edt(free)  # px from each free cell to the nearest blocked one
    thickness = 1.0 + np.floor(3.0 * _smooth_field(rng, free.shape, 4.0))  # 1, 2 or 3 px of wall
    image = np.full(free.shape, UNKNOWN, np.uint8)
    image[(~free) & (outside <= thickness)] = OCCUPIED
    image[free] = FREE
    bite = _smooth_field(rng, free.shape, 2.0)
    for depth in range(1, ragged_px + 1):  # deeper bites are rarer
        image[free & (inside <= depth) & (bite > 1.0 - 0.4 / depth)] = OCCUPIED

    box_center = None
    if centerline is not None and box_size > 0:
        cl = np.asarray(centerline, dtype=np.float64)[:, :2]
        k = int(rng.integers(len(cl) // 4, 3 * len(cl) // 4))  # away from the start
        tangent = cl[(k + 1) % len(cl)] - cl[k - 1]
        tangent /= np.hypot(*tangent)
        center = cl[k] + box_offset * np.array([-tangent[1], tangent[0]])
        col, row = _world_to_image(center[None, :], resolution, origin, h)[0]
        half = 0.5 * box_size / resolution
        r0, r1 = int(round(row - half)), int(round(row + half))
        c0, c1 = int(round(col - half)), int(round(col + half))
        if 0 <= r0 and r1 < h and 0 <= c0 and c1 < w:
            image[r0:r1 + 1, c0:c1 + 1] = OCCUPIED
            image[r0 + 1:r1, c0 + 1:c1] = UNKNOWN  # a box is seen from outside only
            box_center = (float(center[0]), float(center[1]))

    noise = np.zeros(free.shape, bool)
    candidates = np.argwhere((image == FREE) & (inside >= speckle_clearance / resolution))
    if box_center is not None:
        col, row = _world_to_image(np.array([box_center]), resolution, origin, h)[0]
        far = np.hypot(candidates[:, 0] - row, candidates[:, 1] - col) > (box_size + speckle_clearance) / resolution
        candidates = candidates[far]
    if len(candidates) and speckles > 0:
        for r, c in candidates[rng.choice(len(candidates), size=min(speckles, len(candidates)), replace=False)]:
            dr, dc = rng.integers(1, 3, size=2)  # 1x1 .. 2x2 px
            noise[r:r + dr, c:c + dc] = True
        noise &= image == FREE
        image[noise] = OCCUPIED
    return SlamLikeMap(image, float(resolution), tuple(float(v) for v in origin), noise, box_center, float(box_size))


def slamlike_from_map(track_map: TrackMap, *, centerline: np.ndarray | None = None, **options) -> SlamLikeMap:
    """A SLAM-like version of a loaded map (a paper track): its drivable cells, its centerline for the box."""
    cl = track_map.centerline_array if centerline is None else centerline
    free = np.asarray(track_map.free)[::-1]  # back to image orientation
    return make_slamlike(free, track_map.resolution, track_map.origin, cl, **options)


def slamlike_from_generated(track: GeneratedTrack, **options) -> SlamLikeMap:
    """A SLAM-like version of a generated loop (:func:`supsafe.track.generator.generate_track`)."""
    return make_slamlike(track.image > 128, track.resolution, track.origin, track.centerline, **options)


def _pgm_bytes(image: np.ndarray, plain: bool, comment: str) -> bytes:
    h, w = image.shape
    header = f"{'P2' if plain else 'P5'}\n# {comment}\n{w} {h}\n255\n".encode("ascii")
    if not plain:
        return header + np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    rows = (" ".join(str(int(v)) for v in row) for row in image)
    return header + ("\n".join(rows) + "\n").encode("ascii")


def write_slamlike(
    slam: SlamLikeMap,
    prefix: PathLike,
    *,
    image_format: str = "P5",
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
    force: bool = False,
) -> list:
    """Write PREFIX.yaml and PREFIX.pgm (``P5`` binary or ``P2`` plain) or PREFIX.png; returns the paths."""
    if image_format not in _IMAGE_FORMATS:
        raise SupsafeError(f"image_format must be one of {', '.join(_IMAGE_FORMATS)}, got {image_format!r}")
    prefix = Path(prefix)
    image_path = prefix.with_name(prefix.name + (".png" if image_format == "png" else ".pgm"))
    yaml_path = prefix.with_name(prefix.name + ".yaml")
    for p in (yaml_path, image_path):
        if p.exists() and not force:
            raise SupsafeError(f"{p} exists (force=True overwrites it)")
    prefix.parent.mkdir(parents=True, exist_ok=True)
    if image_format == "png":
        Image.fromarray(slam.image).save(image_path)
    else:
        comment = f"supsafe slamlike {slam.resolution:.3f} m/pix"
        image_path.write_bytes(_pgm_bytes(slam.image, image_format == "P2", comment))
    ox, oy, yaw = slam.origin
    yaml_path.write_text(
        f"image: {image_path.name}\nmode: trinary\nresolution: {slam.resolution:g}\n"
        f"origin: [{ox!r}, {oy!r}, {yaw!r}]\nnegate: 0\noccupied_thresh: {occupied_thresh:g}\n"
        f"free_thresh: {free_thresh:g}\n",
        encoding="utf-8",
    )
    return [yaml_path, image_path]
