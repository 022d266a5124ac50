"""Random closed-loop tracks for testing and for lab-sized maps (``supsafe map generate``).

A track is a corridor of constant width around a smooth closed centerline:

1. The centerline shape is a star-shaped polar curve r(θ) = superellipse(θ) · (1 + Σ_k c_k cos(kθ + φ_k))
   with k = 2..5 and small random c_k: a rounded, randomly perturbed box. Star-shaped with r > 0, it
   can never self-intersect.
2. It is scaled so its length is the requested L, and accepted only if (a) its curvature stays below
   ``curvature_margin · tan(max_steer) / wheelbase`` (half of what an F1Tenth car can steer by
   default) and (b) parts of the loop that are far apart along it stay ≥ W + ``min_wall`` apart in
   the plane, so walls between corridor sections are at least ``min_wall`` thick. Otherwise the
   perturbation is damped and another shape drawn (a circle is the last resort); all draws come from
   ``numpy.random.default_rng(seed)``, so a seed always gives the same track.
3. The loop is resampled every ~``spacing`` metres, started in its straightest section, and moved so
   the start is the world origin facing +x; the driving direction is counter-clockwise unless
   ``clockwise``.
4. Pixels whose centre lies within W/2 of the centerline are free (255), everything else is occupied
   (0), with at least ``border`` metres of occupied margin to the image edge.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np
from PIL import Image

from ..errors import SupsafeError
from ..validation import positive_float

__all__ = ["GeneratedTrack", "generate_track", "min_track_length", "write_track"]

PathLike = Union[str, "os.PathLike[str]"]

_DENSE = 4096  # samples of the analytic curve for length and curvature
_MAX_ATTEMPTS = 60
_MAX_PIXELS = 40_000_000  # refuse images beyond ~40 Mpx (a typo in --length or --resolution)


@dataclass(frozen=True)
class GeneratedTrack:
    """A generated map: ``image`` uint8 (row 0 = top, 255 free, 0 occupied) and its centerline."""

    image: np.ndarray
    centerline: np.ndarray  #: [N, 4]: x, y, w_right, w_left [m], driving order, loop not repeated
    resolution: float
    origin: tuple  #: (x, y, yaw) of the bottom-left pixel corner
    width: float  #: corridor width [m]
    seed: int
    length: float  #: closed centerline length [m]
    max_curvature: float  #: largest |curvature| of the centerline [1/m]
    curvature_limit: float  #: the bound it was held below [1/m]
    min_wall: float  #: thinnest wall between corridor sections, as built [m]


def _curvature_limit(max_steer: float, wheelbase: float, margin: float) -> float:
    return margin * math.tan(max_steer) / wheelbase


def min_track_length(width: float, *, max_steer: float = 0.4, wheelbase: float = 0.33,
                     curvature_margin: float = 0.5, min_wall: float = 0.25) -> float:
    """Shortest loop the generator can build: a circle at the curvature limit, wide enough inside."""
    r_min = 1.0 / _curvature_limit(max_steer, wheelbase, curvature_margin)
    return 2.0 * math.pi * max(r_min, 0.5 * (width + min_wall))


def _shape(rng: np.random.Generator, damp: float) -> np.ndarray:
    """Dense (M, 2) samples of one random star-shaped loop (counter-clockwise, unit-ish size)."""
    theta = np.linspace(0.0, 2.0 * np.pi, _DENSE, endpoint=False)
    aspect = 1.0 + damp * rng.uniform(0.0, 1.2)
    expo = 2.0 + damp * rng.uniform(0.0, 2.0)  # 2: ellipse, 4: squircle (long straights)
    rot = rng.uniform(0.0, np.pi)
    ks = np.arange(2, 6)
    amps = damp * rng.normal(0.0, 0.05, size=ks.size) / (ks - 1)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=ks.size)
    c, s = np.abs(np.cos(theta - rot)), np.abs(np.sin(theta - rot))
    r = (c**expo / aspect**expo + s**expo) ** (-1.0 / expo)
    r = r * (1.0 + (amps[:, None] * np.cos(ks[:, None] * theta + phases[:, None])).sum(axis=0))
    return np.column_stack([r * np.cos(theta), r * np.sin(theta)])


def _dense_curvature(p: np.ndarray) -> np.ndarray:
    """Signed curvature of a smooth closed curve sampled at a uniform parameter (periodic differences)."""
    d1 = (np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)) / 2.0
    d2 = np.roll(p, -1, axis=0) - 2.0 * p + np.roll(p, 1, axis=0)
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3


def _closed_arc(p: np.ndarray) -> tuple:
    seg = np.hypot(*(np.roll(p, -1, axis=0) - p).T)
    return np.concatenate([[0.0], np.cumsum(seg)]), float(seg.sum())


def _resample(p: np.ndarray, values: np.ndarray, n: int) -> tuple:
    """n points evenly spaced in arc length along the closed polyline p, and `values` interpolated."""
    s, total = _closed_arc(p)
    closed = np.vstack([p, p[:1]])
    vals = np.concatenate([values, values[:1]])
    t = np.arange(n) * (total / n)
    out = np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])
    return out, np.interp(t, s, vals)


def _min_far_distance(p: np.ndarray, s_sep: float, spacing: float) -> float:
    """Smallest distance between points at least s_sep apart along the loop (both ways)."""
    n = len(p)
    k_sep = int(math.ceil(s_sep / spacing))
    if 2 * k_sep >= n:
        return math.inf
    best = math.inf
    idx = np.arange(n)
    for start in range(0, n, 512):  # chunked: n^2 distances would be large for long loops
        rows = idx[start:start + 512]
        gap = np.abs(rows[:, None] - idx[None, :])
        gap = np.minimum(gap, n - gap)
        d2 = ((p[rows, None, :] - p[None, :, :]) ** 2).sum(axis=2)
        d2[gap < k_sep] = np.inf
        best = min(best, float(d2.min()))
    return math.sqrt(best)


def _rasterise(pts: np.ndarray, half_width: float, res: float, origin: tuple, nx: int, ny: int) -> np.ndarray:
    """Free mask (ny, nx), row 0 at the origin: cell centres within half_width of the closed polyline."""
    d2 = np.full((ny, nx), np.inf)
    reach = half_width + res
    ox, oy = origin[0], origin[1]
    b_all = np.roll(pts, -1, axis=0)
    for a, b in zip(pts, b_all):  # per segment, only the cells of its bounding box
        lo = np.minimum(a, b) - reach
        hi = np.maximum(a, b) + reach
        i0, i1 = max(int((lo[0] - ox) / res), 0), min(int((hi[0] - ox) / res) + 1, nx)
        j0, j1 = max(int((lo[1] - oy) / res), 0), min(int((hi[1] - oy) / res) + 1, ny)
        cx = ox + (np.arange(i0, i1) + 0.5) * res
        cy = oy + (np.arange(j0, j1) + 0.5) * res
        d = b - a
        px = cx[None, :] - a[0]
        py = cy[:, None] - a[1]
        t = np.clip((px * d[0] + py * d[1]) / (d @ d), 0.0, 1.0)
        e2 = (px - t * d[0]) ** 2 + (py - t * d[1]) ** 2
        np.minimum(d2[j0:j1, i0:i1], e2, out=d2[j0:j1, i0:i1])
    return d2 <= half_width * half_width


def generate_track(
    length: float,
    width: float,
    seed: int,
    resolution: float = 0.05,
    *,
    spacing: float = 0.1,
    max_steer: float = 0.4,
    wheelbase: float = 0.33,
    curvature_margin: float = 0.5,
    min_wall: float = 0.25,
    border: float = 0.5,
    clockwise: bool = False,
) -> GeneratedTrack:
    """A random closed track of centerline length ``length`` [m] and corridor ``width`` [m]."""
    length = positive_float("track generator: length", length)
    width = positive_float("track generator: width", width)
    res = positive_float("track generator: resolution", resolution)
    spacing = positive_float("track generator: spacing", spacing)
    for name, v in (("max_steer", max_steer), ("wheelbase", wheelbase), ("curvature_margin", curvature_margin),
                    ("min_wall", min_wall), ("border", border)):
        positive_float(f"track generator: {name}", v)
    if not 0 < max_steer < math.pi / 2:
        raise SupsafeError(f"track generator: max_steer must be in (0, pi/2) rad, got {max_steer}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SupsafeError(f"track generator: seed must be an integer >= 0, got {seed!r}")
    if width < 4 * res:
        raise SupsafeError(f"track generator: width {width} m is under 4 pixels at resolution {res} m")
    if min_wall < 2 * res:
        raise SupsafeError(f"track generator: min_wall {min_wall} m is under 2 pixels at resolution {res} m")
    if spacing > length / 8:
        raise SupsafeError(f"track generator: spacing {spacing} m is too coarse for a {length} m loop")
    kappa_max = _curvature_limit(max_steer, wheelbase, curvature_margin)
    r_min = 1.0 / kappa_max
    sep = width + min_wall  # centre-to-centre distance that leaves a min_wall wall between corridors
    if sep > 2.0 * r_min:
        raise SupsafeError(
            f"track generator: width {width} m + min_wall {min_wall} m exceeds twice the minimum turning "
            f"radius {r_min:.2f} m (curvature limit {kappa_max:.3f} 1/m): corridors would overlap in turns"
        )
    l_min = min_track_length(width, max_steer=max_steer, wheelbase=wheelbase,
                             curvature_margin=curvature_margin, min_wall=min_wall)
    if length < l_min:
        raise SupsafeError(
            f"track generator: length {length} m is too short; with curvature below {kappa_max:.3f} 1/m "
            f"and width {width} m the shortest loop is {l_min:.2f} m"
        )
    extent = length / math.pi + width + 2 * border  # a generous bound on the image side [m]
    if (extent / res) ** 2 > _MAX_PIXELS:
        raise SupsafeError(
            f"track generator: a {length} m track at {res} m/px needs an image of about "
            f"{int(extent / res)}^2 px; use a coarser resolution"
        )

    rng = np.random.default_rng(int(seed))
    n = max(int(round(length / spacing)), 16)
    s_sep = 0.5 * math.pi * sep  # beyond this arc distance, a curve with |kappa| <= 1/r_min is >= sep away
    chosen = None
    for attempt in range(_MAX_ATTEMPTS + 1):
        if attempt < _MAX_ATTEMPTS:
            dense = _shape(rng, damp=0.93**attempt)
        else:  # last resort: a circle always passes once length >= l_min
            theta = np.linspace(0.0, 2.0 * np.pi, _DENSE, endpoint=False)
            dense = np.column_stack([np.cos(theta), np.sin(theta)])
        kappa = _dense_curvature(dense)
        _, perimeter = _closed_arc(dense)
        scale = length / perimeter
        dense = dense * scale
        kappa = kappa / scale
        if np.abs(kappa).max() > kappa_max:
            continue
        pts, k_pts = _resample(dense, kappa, n)
        pts *= length / _closed_arc(pts)[1]  # the polyline, not the curve, has length L
        if _min_far_distance(pts, s_sep, length / n) < sep:
            continue
        chosen = (pts, k_pts)
        break
    if chosen is None:  # cannot happen for length >= l_min, but never return an unchecked track
        raise SupsafeError(f"track generator: no valid shape found for length {length} m, width {width} m")
    pts, k_pts = chosen

    # Start in the straightest stretch: the point whose +-1.5 m neighbourhood has the least |kappa|.
    half = max(1, int(round(1.5 / (length / n))))
    windows = np.abs(np.stack([np.roll(k_pts, s) for s in range(-half, half + 1)])).max(axis=0)
    start = int(np.argmin(windows))
    pts = np.roll(pts, -start, axis=0)
    if clockwise:
        pts = np.vstack([pts[:1], pts[:0:-1]])
    # Start at (0, 0) facing +x (the first segment's direction, what Centerline.heading_at(0) reports).
    pts = pts - pts[0]
    d = pts[1] - pts[0]
    h = math.atan2(d[1], d[0])
    rot = np.array([[math.cos(h), math.sin(h)], [-math.sin(h), math.cos(h)]])
    pts = pts @ rot.T
    pts[0] = 0.0

    pad = 0.5 * width + max(border, 4 * res)
    lo = pts.min(axis=0) - pad
    hi = pts.max(axis=0) + pad
    ox = round(math.floor(lo[0] / res) * res, 9)
    oy = round(math.floor(lo[1] / res) * res, 9)
    nx = int(math.ceil((hi[0] - ox) / res))
    ny = int(math.ceil((hi[1] - oy) / res))
    origin = (ox, oy, 0.0)
    free = _rasterise(pts, 0.5 * width, res, origin, nx, ny)
    assert not (free[0].any() or free[-1].any() or free[:, 0].any() or free[:, -1].any())
    image = np.where(free[::-1], 255, 0).astype(np.uint8)

    # Curvature and wall figures of the final polyline (discrete: turning angle / mean segment length).
    seg = np.roll(pts, -1, axis=0) - pts
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.angle(np.exp(1j * (ang - np.roll(ang, 1))))
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    kappa_poly = turn / (0.5 * (seg_len + np.roll(seg_len, 1)))
    min_wall_built = _min_far_distance(pts, s_sep, length / n) - width
    half_w = np.full(len(pts), 0.5 * width)
    return GeneratedTrack(
        image=image,
        centerline=np.column_stack([pts, half_w, half_w]),
        resolution=res,
        origin=origin,
        width=width,
        seed=int(seed),
        length=float(seg_len.sum()),
        max_curvature=float(np.abs(kappa_poly).max()),
        curvature_limit=kappa_max,
        min_wall=float(min_wall_built),
    )


def _fmt(x: float) -> str:
    return f"{x:.9g}"


def write_track(
    track: GeneratedTrack, out: PathLike, *, force: bool = False, command: str | None = None
) -> list:
    """Write ``out``.yaml, ``out``.png and ``out``_centerline.csv (``out`` = DIR/NAME); returns the paths.

    Refuses to overwrite any existing file unless ``force``; ``command`` is recorded in the yaml."""
    out = Path(out)
    if out.suffix.lower() in (".yaml", ".yml", ".png"):
        out = out.with_suffix("")
    name = out.name
    if not name or name in (".", ".."):
        raise SupsafeError(f"{out}: output must be DIR/NAME, with a map name")
    paths = [out.with_name(f"{name}.yaml"), out.with_name(f"{name}.png"), out.with_name(f"{name}_centerline.csv")]
    existing = [str(p) for p in paths if p.exists()]
    if existing and not force:
        raise SupsafeError(f"refusing to overwrite existing file(s): {', '.join(existing)} (use --force)")
    if out.parent.exists() and not out.parent.is_dir():
        raise SupsafeError(f"{out.parent}: not a directory")
    out.parent.mkdir(parents=True, exist_ok=True)

    yaml_lines = []
    if command:
        yaml_lines.append(f"# Generated by: {command}")
    yaml_lines.append(
        f"# supsafe track generator: length {track.length:.2f} m, width {track.width:g} m, seed {track.seed}"
    )
    yaml_lines += [
        f"image: {name}.png",
        f"resolution: {_fmt(track.resolution)}",
        f"origin: [{_fmt(track.origin[0])}, {_fmt(track.origin[1])}, {_fmt(track.origin[2])}]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    csv_lines = ["# x_m, y_m, w_tr_right_m, w_tr_left_m"]
    csv_lines += [",".join(f"{v:.6f}" for v in row) for row in track.centerline]

    umask = os.umask(0)
    os.umask(umask)

    def _atomic(path: Path, write) -> None:
        # Write beside the target, then rename: an interrupted run never leaves a half-written map.
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        os.close(fd)
        try:
            write(tmp)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    _atomic(paths[1], lambda p: Image.fromarray(track.image).save(p, format="PNG", optimize=True))
    _atomic(paths[2], lambda p: Path(p).write_text("\n".join(csv_lines) + "\n", encoding="utf-8"))
    _atomic(paths[0], lambda p: Path(p).write_text("\n".join(yaml_lines) + "\n", encoding="utf-8"))
    return paths
