"""The on-disk kernel cache: one file per (map, kernel parameters), built once and reused.

The file name carries a digest of the map's occupancy hash, size, resolution and origin and of every
kernel parameter, and the loader checks the map hash and parameters again, so a stale or foreign file
is rebuilt rather than trusted. Files are written to a temporary name and renamed, so parallel
processes (the study) may build the same kernel at once without reading a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Optional, Union

from .. import _core
from ..errors import SupsafeError
from ..track.maps import TrackMap
from .kernel import build_kernel, kernel_params, load_kernel

__all__ = ["default_cache_dir", "kernel_cache_path", "get_kernel"]

PathLike = Union[str, "os.PathLike[str]"]


def default_cache_dir() -> Path:
    """``$SUPSAFE_CACHE_DIR``, else ``$XDG_CACHE_HOME/supsafe/kernels``, else ``~/.cache/supsafe/kernels``."""
    env = os.environ.get("SUPSAFE_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "supsafe" / "kernels"


def _digest(track_map: TrackMap, params: _core.KernelParams) -> str:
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


def kernel_cache_path(track_map: TrackMap, params: _core.KernelParams, cache_dir: Optional[PathLike] = None) -> Path:
    """Where the kernel of ``track_map`` with ``params`` is cached."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    profile = params.to_dict()["profile"]
    return root / f"{track_map.name}-{profile}-{_digest(track_map, params)}.kernel"


def get_kernel(track_map: TrackMap, params: Optional[_core.KernelParams] = None, *, profile: str = "robust",
               cache_dir: Optional[PathLike] = None, use_cache: bool = True, threads: int = 0):
    """The kernel of ``track_map``: loaded from the cache when a valid file exists, else built (and
    cached). Returns ``(kernel, info)`` where ``info`` has ``path``, ``cached`` and ``build_s``."""
    params = params if params is not None else kernel_params(profile)
    path = kernel_cache_path(track_map, params, cache_dir) if use_cache else None
    if path is not None and path.is_file():
        try:
            kernel = load_kernel(path, track_map, params=params)
            return kernel, {"path": path, "cached": True, "build_s": 0.0}
        except SupsafeError:
            pass  # stale or damaged: rebuild and overwrite below
    start = time.perf_counter()
    kernel = build_kernel(track_map, params=params, threads=threads)
    build_s = time.perf_counter() - start
    if path is not None:
        _write_atomically(kernel, path)
    return kernel, {"path": path, "cached": False, "build_s": build_s}


def _write_atomically(kernel: _core.ViabilityKernel, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        kernel.save(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
