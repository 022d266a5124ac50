"""Viability kernel: build, load, export and plot (a façade over ``supsafe._core.ViabilityKernel``).

The kernel is the set of discretised states (cell, heading bin, steering bin) from which the car can
be kept collision-free forever with one of a few steering modes at constant speed. Two profiles:
``robust`` (the default; sound under discretisation, see ``cpp/include/supsafe/kernel.hpp``) and
``paper`` (Evans et al.'s choices, for comparison). Every bad input raises
:class:`~supsafe.errors.SupsafeError` with a message naming the problem.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Union

import numpy as np

from .._core import KernelParams, OccupancyGrid, ViabilityKernel
from ..cache import default_cache_dir
from ..errors import SupsafeError
from ..track.maps import TrackMap, load_map

__all__ = [
    "PROFILES",
    "KernelParams",
    "ViabilityKernel",
    "build_kernel",
    "export_npz",
    "kernel_params",
    "kernel_summary",
    "load_kernel",
    "plot_kernel",
    "read_kernel",
    "table_cache_dir",
]

PROFILES = ("robust", "paper")
PathLike = Union[str, "os.PathLike[str]"]
MapLike = Union[TrackMap, OccupancyGrid, PathLike]
#: Where a speed kernel's successor table is kept between builds and loads: True (the default) is the
#: ``tables`` folder of :func:`~supsafe.cache.default_cache_dir`, a path that folder, None or False none.
#: A kernel file does not store its table (hundreds of MB for a speed kernel): without a cache every
#: load regenerates it (27 s for lab17 to 6 m/s at 30 cells/m on 2 threads; 0.6 s from the cache). The
#: C++ side reads a table there only if this very build wrote it for exactly these parameters
#: (``cpp/src/table_cache.cpp``); a cache folder that cannot be written only costs the time.
TableCache = Union[PathLike, bool, None]


def table_cache_dir(table_cache: TableCache = True) -> str:
    """The successor-table cache folder for the C++ calls ("" for none); see :data:`TableCache`."""
    if table_cache is True:
        return str(default_cache_dir() / "tables")
    if table_cache is None or table_cache is False:
        return ""
    return os.fspath(table_cache)


def _clean(exc: Exception) -> str:
    return str(exc).removeprefix("supsafe: ")


def _about(path: Path, exc: Exception) -> str:
    """The error of reading ``path``, naming the file (the C++ messages mostly do already)."""
    message = _clean(exc)
    return message if str(path) in message else f"{path}: {message}"


def _grid(track_map: MapLike) -> OccupancyGrid:
    if isinstance(track_map, OccupancyGrid):
        return track_map
    if isinstance(track_map, TrackMap):
        return track_map.grid
    return load_map(track_map).grid


def kernel_params(profile: str = "robust", **overrides) -> KernelParams:
    """Parameters of a profile with single fields overridden (``None`` values are ignored).
    Raises SupsafeError for an unknown profile or field, or a value out of range."""
    if profile not in PROFILES:
        raise SupsafeError(f"unknown kernel profile {profile!r}: use one of {', '.join(PROFILES)}")
    params = KernelParams.paper() if profile == "paper" else KernelParams.robust()
    if profile == "robust" and overrides.get("intermediate_points") is None:
        # The robust profile checks the footprint at every physics step of a transition, whatever
        # its length.
        t, dt = overrides.get("transition_time"), overrides.get("dt")
        if t is not None or dt is not None:
            steps = round((t if t is not None else params.transition_time) / (dt if dt is not None else params.dt))
            overrides = dict(overrides, intermediate_points=max(0, int(steps) - 1))
    for key, value in overrides.items():
        if value is None:
            continue
        if key == "mu":  # the floor's friction: the vehicle model's, recorded in the kernel file
            vehicle = params.vehicle
            vehicle.mu = float(value)
            params.vehicle = vehicle
            continue
        if key in ("profile",) or not hasattr(params, key):
            raise SupsafeError(f"unknown kernel parameter {key!r}")
        try:
            setattr(params, key, value)
        except (TypeError, ValueError) as exc:
            raise SupsafeError(f"kernel parameter {key}: {_clean(exc)}") from None
    try:
        params.validate()
    except ValueError as exc:
        raise SupsafeError(_clean(exc)) from None
    return params


def build_kernel(
    track_map: MapLike,
    profile: str = "robust",
    *,
    threads: int = 0,
    progress: Callable[[int, int], None] | None = None,
    params: KernelParams | None = None,
    table_cache: TableCache = True,
    **overrides,
) -> ViabilityKernel:
    """Build the kernel of a map (a TrackMap, an OccupancyGrid, or a map yaml path / shipped name).
    ``progress(iteration, removed_states)`` is called between sweeps. A map with no drivable state
    gives an empty kernel (``kernel.empty``), not an error. ``table_cache``: see :data:`TableCache`."""
    if params is None:
        params = kernel_params(profile, **overrides)
    elif overrides:
        raise SupsafeError("give either params or field overrides, not both")
    grid = _grid(track_map)
    try:
        return ViabilityKernel.build(grid, params, threads=threads, progress=progress,
                                     table_cache=table_cache_dir(table_cache))
    except ValueError as exc:
        raise SupsafeError(_clean(exc)) from None


def load_kernel(path: PathLike, track_map: MapLike, *, params: KernelParams | None = None,
                table_cache: TableCache = True) -> ViabilityKernel:
    """The one loader of kernel files (written by ``kernel.save``). It must have been built for this map (and,
    with ``params``, with exactly these parameters); any mismatch, truncation or corruption raises
    SupsafeError naming it. ``table_cache``: see :data:`TableCache`."""
    p = Path(os.fspath(path))
    if not p.is_file():
        raise SupsafeError(f"{p}: kernel file not found")
    grid = _grid(track_map)
    try:
        return ViabilityKernel.load(str(p), grid, params, table_cache=table_cache_dir(table_cache))
    except (RuntimeError, ValueError, OSError) as exc:
        raise SupsafeError(_about(p, exc)) from None


def read_kernel(path: PathLike, *, table_cache: TableCache = True) -> ViabilityKernel:
    """Read a kernel file without checking which map it was built for (to inspect or export it; a
    supervisor must use :func:`load_kernel` with its map). ``table_cache``: see :data:`TableCache`."""
    p = Path(os.fspath(path))
    if not p.is_file():
        raise SupsafeError(f"{p}: kernel file not found")
    try:
        return ViabilityKernel.read(str(p), table_cache=table_cache_dir(table_cache))
    except (RuntimeError, ValueError, OSError) as exc:
        raise SupsafeError(_about(p, exc)) from None


def kernel_summary(kernel: ViabilityKernel) -> dict:
    """What a kernel is: grid, parameters and the build's figures."""
    s = kernel.stats
    return {
        "profile": kernel.params.to_dict()["profile"],
        "grid": [kernel.nx, kernel.ny, kernel.headings, kernel.steer_bins],
        "cell_size": kernel.cell_size,
        "states": s["states"],
        "drivable_states": s["drivable_states"],
        "safe_states": s["safe_states"],
        "safe_fraction": s["safe_fraction"],
        "safe_fraction_of_free": s["safe_fraction_of_free"],
        "iterations": s["iterations"],
        "build_s": s["build_seconds"],
        "empty": kernel.empty,
    }


def heading_centres(kernel: ViabilityKernel) -> np.ndarray:
    """World-frame centre angle of each heading bin [rad]."""
    return np.array([kernel.heading_center(h) for h in range(kernel.headings)])


def steer_centres(kernel: ViabilityKernel) -> np.ndarray:
    """Steering angle at the centre of each steering bin (the mode angles; 0 for the paper)."""
    if kernel.steer_bins == 1:
        return np.zeros(1)
    return np.array([kernel.mode_steer(m) for m in range(kernel.steer_bins)])


def export_npz(kernel: ViabilityKernel, path: PathLike) -> Path:
    """Write ``safe`` (bool [nx, ny, headings]: safe whatever the steering; [0, 0, :] at the map
    origin, x along the map's x axis), ``origin`` [x, y, yaw], ``cell_size`` (m), ``headings`` (bin
    centres, world frame, rad), and for the robust profile ``safe_by_steer`` as a packed bit array
    (``np.unpackbits(..., axis=3, count=steer_bins)`` restores [nx, ny, headings, steer_bins]) with
    ``steer_centres``."""
    out = Path(os.fspath(path))
    arrays = {
        "safe": kernel.safe,
        "origin": np.asarray(kernel.origin, dtype=float),
        "cell_size": np.float64(kernel.cell_size),
        "headings": heading_centres(kernel),
        "steer_centres": steer_centres(kernel),
        "profile": np.str_(kernel.params.to_dict()["profile"]),
        "map_hash": np.uint64(kernel.map_hash),
    }
    if kernel.steer_bins > 1:
        per = np.stack([kernel.safe_array(steer_bin=s) for s in range(kernel.steer_bins)], axis=3)
        arrays["safe_by_steer"] = np.packbits(per, axis=3)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "wb") as f:
            np.savez_compressed(f, **arrays)
    except OSError as exc:
        raise SupsafeError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return out


def plot_kernel(
    kernel: ViabilityKernel,
    track_map: TrackMap | OccupancyGrid,
    path: PathLike,
    *,
    headings: list | None = None,
) -> Path:
    """Save a PNG of the kernel over the track for a few headings (like the paper's figure: the
    kernel shrinks in from the walls, differently for each direction of travel). Headings are world
    angles in degrees; by default 0, 90, 180 and 270."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = track_map.grid if isinstance(track_map, TrackMap) else track_map
    if grid.hash != kernel.map_hash:
        raise SupsafeError("plot_kernel: the map is not the one the kernel was built for")
    degs = [0.0, 90.0, 180.0, 270.0] if headings is None else [float(h) for h in headings]
    i0, j0, bw, bh = kernel.bbox
    safe = kernel.safe_array(crop=True) if bw and bh else np.zeros((1, 1, kernel.headings), bool)
    drivable = kernel.drivable_array(crop=True) if bw and bh else safe
    res = grid.resolution
    free: np.ndarray = grid.free_cells.astype(bool)
    ox, oy, _ = grid.origin
    map_extent = [ox, ox + grid.nx * res, oy, oy + grid.ny * res]
    cs = kernel.cell_size
    k_extent = [ox + i0 * cs, ox + (i0 + max(bw, 1)) * cs, oy + j0 * cs, oy + (j0 + max(bh, 1)) * cs]
    cols = min(2, len(degs))
    rows = (len(degs) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 5.0 * rows), squeeze=False)
    origin_yaw = kernel.origin[2]
    for ax, deg in zip(axes.flat, degs):
        h = kernel.params.heading_bin(np.radians(deg) - origin_yaw)
        ax.imshow(~free, origin="lower", extent=map_extent, cmap="Greys", vmin=0, vmax=1.6)
        layer = np.zeros(safe.shape[:2] + (4,))
        layer[drivable[:, :, h]] = (1.0, 0.55, 0.1, 0.55)  # drivable but not safe: orange
        layer[safe[:, :, h]] = (0.1, 0.6, 0.2, 0.85)  # safe: green
        ax.imshow(layer.transpose(1, 0, 2), origin="lower", extent=k_extent, interpolation="nearest")
        ax.set_title(f"heading {deg:g}° (bin {h}): green safe, orange drivable only")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
    for ax in list(axes.flat)[len(degs) :]:
        ax.axis("off")
    s = kernel.stats
    fig.suptitle(
        f"{kernel.params.to_dict()['profile']} kernel: {s['safe_states']:,} safe of {s['drivable_states']:,} "
        f"drivable states ({100 * s['safe_fraction']:.1f} %)"
    )
    fig.tight_layout()
    out = Path(os.fspath(path))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise SupsafeError(f"{out}: cannot write: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out

