"""The on-disk kernel cache: one file per (map content, kernel parameters), built once and reused.

The file name is a digest of the map's occupancy hash, size, resolution and origin and of every
kernel parameter — not of the map's name, so a renamed copy of a map reuses its kernel — and the
loader checks the map hash and parameters again, so a stale or foreign file is rebuilt rather than
trusted. Files are written to a temporary name and renamed, so parallel processes (the study) may
build the same kernel at once without reading a half-written file. A cache folder that cannot be
written is not an error: the kernel is built and kept in memory, with one warning line.

The default robust kernel (no ``params`` given) is chosen per map by
:func:`supsafe.safety.kernel_choice.choose_kernel_params`; the choice is cached too (a small json
beside the kernels, keyed like them), so a second run loads the chosen kernel without rebuilding
the candidates before it.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Optional, Union

import numpy as np

from .. import _core
from ..cache import default_cache_dir  # the folder it shares with extracted centerlines
from ..errors import SupsafeError
from ..track.maps import TrackMap
from .coverage import centerline_coverage
from .kernel import build_kernel, kernel_params, load_kernel
from .kernel_choice import (
    DEFAULT_TARGET_COVERAGE,
    KernelChoice,
    candidate_params,
    choose_kernel_params,
    describe_params,
)

__all__ = ["default_cache_dir", "kernel_cache_path", "choice_cache_path", "get_kernel"]

Say = Optional[Callable[[str], None]]

PathLike = Union[str, "os.PathLike[str]"]


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


_warned_dirs: set = set()


def _warn_unwritable(root: Path, exc: OSError, say: Say) -> None:
    """One warning line per cache folder and process: the kernel works, it is just not kept."""
    if root in _warned_dirs:
        return
    _warned_dirs.add(root)
    if say is not None:
        say(f"warning: kernel cache {root} is not writable ({exc.strerror or exc}): the kernel is kept in memory "
            "only (set SUPSAFE_CACHE_DIR to a writable folder to keep it)")


def _digest(track_map: TrackMap, params: _core.KernelParams, extra: dict | None = None) -> str:
    grid = track_map.grid
    key = {
        "map_hash": int(grid.hash),
        "shape": list(grid.shape),
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "params": params.to_dict(),
        "core": _core.__version__,
    }
    if extra:
        key.update(extra)
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _root(cache_dir: PathLike | None) -> Path:
    return Path(cache_dir) if cache_dir is not None else default_cache_dir()


def kernel_cache_path(track_map: TrackMap, params: _core.KernelParams, cache_dir: PathLike | None = None) -> Path:
    """Where the kernel of ``track_map`` with ``params`` is cached (named by content, not by map name)."""
    profile = params.to_dict()["profile"]
    return _root(cache_dir) / f"{profile}-{_digest(track_map, params)}.kernel"


def choice_cache_path(track_map: TrackMap, base: _core.KernelParams, target: float,
                      cache_dir: PathLike | None = None) -> Path:
    """Where the per-map choice of the robust kernel's parameters (from ``base``) is cached."""
    # The candidates and the centerline are part of the key: a changed order of candidates, or the
    # same map with another centerline (what the coverage is measured along), makes a new choice.
    ladder = [describe_params(p) for p in candidate_params(base)]
    line = track_map.centerline_array
    centerline = None if line is None else hashlib.sha256(np.ascontiguousarray(line, np.float64).tobytes()).hexdigest()
    extra = {"target": float(target), "ladder": ladder, "centerline": centerline}
    return _root(cache_dir) / f"choice-{_digest(track_map, base, extra)}.json"


def get_kernel(track_map: TrackMap, params: _core.KernelParams | None = None, *, profile: str = "robust",
               cache_dir: PathLike | None = None, use_cache: bool = True, threads: int = 0,
               say: Say = _to_stderr, target_coverage: float = DEFAULT_TARGET_COVERAGE):
    """The kernel of ``track_map``: loaded from the cache when a valid file exists, else built (and
    cached). Returns ``(kernel, info)`` where ``info`` has ``path``, ``cached`` and ``build_s``.

    Without ``params``, the robust profile's modes and speed are chosen for the map (a map with a
    centerline; see :mod:`supsafe.safety.kernel_choice`) and ``info["choice"]`` is the
    :class:`~supsafe.safety.kernel_choice.KernelChoice`; raises its
    :class:`~supsafe.safety.kernel_choice.KernelChoiceError` when nothing covers the track.
    ``say(line)`` hears each build (and the choice, and an unwritable cache); None is silent."""
    if params is None and profile == "robust" and track_map.centerline_array is not None:
        return _chosen_kernel(track_map, kernel_params("robust"), cache_dir=cache_dir, use_cache=use_cache,
                              threads=threads, say=say, target=target_coverage)
    params = params if params is not None else kernel_params(profile)
    return _cached_kernel(track_map, params, cache_dir=cache_dir, use_cache=use_cache, threads=threads, say=say)


def _cached_kernel(track_map: TrackMap, params: _core.KernelParams, *, cache_dir, use_cache: bool, threads: int,
                   say: Say, announce: bool = True):
    path = kernel_cache_path(track_map, params, cache_dir) if use_cache else None
    # Speed kernels' successor tables are cached beside the kernels (the same table serves every map).
    tables = _root(cache_dir) / "tables" if use_cache else None
    if path is not None and path.is_file():
        try:
            kernel = load_kernel(path, track_map, params=params, table_cache=tables)
            return kernel, {"path": path, "cached": True, "build_s": 0.0}
        except SupsafeError:
            pass  # stale or damaged: rebuild and overwrite below
    if announce and say is not None:
        say(f"building the {params.to_dict()['profile']} kernel of {track_map.name} ({describe_params(params)}) ...")
    start = time.perf_counter()
    kernel = build_kernel(track_map, params=params, threads=threads, table_cache=tables)
    build_s = time.perf_counter() - start
    if announce and say is not None:
        say(f"  built in {build_s:.1f} s: {100 * kernel.stats['safe_fraction']:.1f} % of drivable states safe")
    if path is not None:
        try:
            _write_atomically(kernel, path)
        except OSError as exc:
            _warn_unwritable(path.parent, exc, say)
            path = None
    return kernel, {"path": path, "cached": False, "build_s": build_s}


def _chosen_kernel(track_map: TrackMap, base: _core.KernelParams, *, cache_dir, use_cache: bool, threads: int,
                   say: Say, target: float):
    record_path = choice_cache_path(track_map, base, target, cache_dir) if use_cache else None
    record = _read_record(record_path)
    if record is not None:
        params = kernel_params("robust", modes=int(record["modes"]), speed=float(record["speed"]),
                               headings=int(record.get("headings", base.headings)),
                               cells_per_metre=float(record.get("cells_per_metre", base.cells_per_metre)))
        kernel, info = _cached_kernel(track_map, params, cache_dir=cache_dir, use_cache=use_cache,
                                      threads=threads, say=say)
        choice = KernelChoice(params, kernel, centerline_coverage(kernel, track_map), (),
                              tuple(record["reasons"]), target, cached=True)
        if say is not None:
            say(f"{choice.describe()} (cached choice)")
        return kernel, dict(info, choice=choice)

    built = []

    def build(params: _core.KernelParams) -> tuple:
        kernel, info = _cached_kernel(track_map, params, cache_dir=cache_dir, use_cache=use_cache, threads=threads,
                                      say=say, announce=False)
        built.append(info)
        return kernel, info

    choice = choose_kernel_params(track_map, base=base, target_coverage=target, progress=say, build=build)
    if say is not None and len(choice.attempts) > 1:
        say(choice.describe())
    if record_path is not None:
        try:
            _write_text_atomically(record_path, json.dumps(
                {"modes": choice.modes, "speed": choice.speed, "headings": int(choice.params.headings),
                 "cells_per_metre": float(choice.params.cells_per_metre),
                 "reasons": list(choice.reasons)}) + "\n")
        except OSError as exc:
            _warn_unwritable(record_path.parent, exc, say)
    last = built[-1]
    info = {"path": last["path"], "cached": all(i["cached"] for i in built),
            "build_s": sum(i["build_s"] for i in built), "choice": choice}
    return choice.kernel, info


def _read_record(path: Path | None) -> dict | None:
    if path is None or not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(record, dict) and {"modes", "speed", "reasons"} <= record.keys():
            return record
    except (OSError, ValueError):
        pass
    return None  # unreadable or foreign: choose again


def _write_text_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        Path(tmp).write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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
