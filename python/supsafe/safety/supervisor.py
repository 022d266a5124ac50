"""The safety supervisor from Python: build (or reuse a cached) viability kernel for a map and wrap
it with the C++ :class:`supsafe._core.Supervisor`.

Kernels are cached on disk, one file per (map, kernel parameters): the file name carries a digest of
the map's occupancy hash, size, resolution and origin and of every kernel parameter, and the loader
checks the map hash and parameters again, so a stale or foreign file is rebuilt rather than trusted.
Files are written to a temporary name and renamed, so parallel processes (the study) may build the
same kernel at once without reading a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Optional, Union

from .. import _core
from ..errors import SupsafeError

__all__ = ["default_cache_dir", "kernel_params", "kernel_cache_path", "get_kernel", "make_supervisor"]

PathLike = Union[str, "os.PathLike[str]"]

def default_cache_dir() -> Path:
    """``$SUPSAFE_CACHE_DIR``, else ``$XDG_CACHE_HOME/supsafe/kernels``, else ``~/.cache/supsafe/kernels``."""
    env = os.environ.get("SUPSAFE_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "supsafe" / "kernels"


def kernel_params(profile: str = "robust", **overrides) -> "_core.KernelParams":
    """Validated kernel parameters of a profile (``"robust"`` or ``"paper"``) with field overrides."""
    if profile not in ("robust", "paper"):
        raise SupsafeError(f"unknown kernel profile '{profile}' (expected robust or paper)")
    try:
        params = _core.KernelParams(profile=profile, **overrides)
        params.validate()
    except (TypeError, ValueError) as exc:
        raise SupsafeError(f"kernel parameters: {str(exc).removeprefix('supsafe: ')}") from None
    return params


def _digest(track_map, params) -> str:
    grid = track_map.grid
    key = {
        "map_hash": int(grid.hash),
        "shape": list(grid.shape),
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "params": params.to_dict(),
        "core": _core.__version__,
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def kernel_cache_path(track_map, params, cache_dir: Optional[PathLike] = None) -> Path:
    """Where the kernel of ``track_map`` with ``params`` is cached."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    profile = params.to_dict()["profile"]
    return root / f"{track_map.name}-{profile}-{_digest(track_map, params)}.kernel"


def get_kernel(track_map, params=None, *, profile: str = "robust", cache_dir: Optional[PathLike] = None,
               use_cache: bool = True, threads: int = 0):
    """The kernel of ``track_map``: loaded from the cache when a valid file exists, else built (and
    cached). Returns ``(kernel, info)`` where ``info`` has ``path``, ``cached`` and ``build_s``."""
    import time

    params = params if params is not None else kernel_params(profile)
    path = kernel_cache_path(track_map, params, cache_dir) if use_cache else None
    if path is not None and path.is_file():
        try:
            kernel = _core.ViabilityKernel.load(str(path), track_map.grid, params)
            return kernel, {"path": path, "cached": True, "build_s": 0.0}
        except (RuntimeError, ValueError, OSError):
            pass  # stale or damaged: rebuild and overwrite below
    start = time.perf_counter()
    kernel = _core.ViabilityKernel.build(track_map.grid, params, threads=threads)
    build_s = time.perf_counter() - start
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        os.close(fd)
        try:
            kernel.save(tmp)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return kernel, {"path": path, "cached": False, "build_s": build_s}


def make_supervisor(
    track_map,
    kernel=None,
    *,
    profile: str = "robust",
    cache_dir: Optional[PathLike] = None,
    params=None,
    supervisor_params=None,
):
    """A :class:`supsafe._core.Supervisor` for ``track_map`` (a :class:`~supsafe.track.maps.TrackMap`, or a
    map name/path).

    ``kernel`` is ``None`` (build or reuse the cached kernel of ``profile``/``params``), a kernel
    file path (loaded and checked against the map), or a :class:`~supsafe._core.ViabilityKernel`.
    ``supervisor_params`` defaults to the check matching the kernel's profile. The kernel's safe set
    must not be empty: a supervisor over an empty kernel could only ever stop the car."""
    from ..track.maps import load_map

    if not hasattr(track_map, "grid"):
        track_map = load_map(track_map, require_centerline=True)
    if track_map.centerline is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: the supervisor's fallback needs one")
    if kernel is None:
        kernel, _ = get_kernel(track_map, params, profile=profile, cache_dir=cache_dir)
    elif isinstance(kernel, (str, os.PathLike)):
        kpath = Path(kernel)
        if not kpath.is_file():
            raise SupsafeError(f"{kpath}: kernel file not found")
        try:
            kernel = _core.ViabilityKernel.load(str(kpath), track_map.grid)
        except (RuntimeError, ValueError) as exc:
            raise SupsafeError(f"{kpath}: {str(exc).removeprefix('supsafe: ')}") from None
    elif not isinstance(kernel, _core.ViabilityKernel):
        raise SupsafeError(f"kernel must be None, a path or a ViabilityKernel, got {type(kernel).__name__}")
    if kernel.stats["safe_states"] == 0:
        raise SupsafeError(
            f"the viability kernel of map '{track_map.name}' is empty ({kernel.params.to_dict()['profile']} "
            "profile): no state can be kept safe, so there is nothing to supervise"
            + (" (try kernel profile 'paper')" if kernel.params.to_dict()["profile"] == "robust" else "")
        )
    if supervisor_params is None:
        supervisor_params = _core.SupervisorParams.for_kernel(kernel.params)
    return _core.Supervisor(kernel, track_map.centerline, supervisor_params)
