"""The kernel-cache files the runs read, and how they reach a worker that cannot see the driver's
kernel cache.

The driver builds (or finds) every kernel before any run is sent (:func:`supsafe.execution.train_task.prepare_kernels`)
and names the files a run's :func:`~supsafe.safety.kernel_cache.get_kernel` will look for: the
kernel file and, for the robust kernel chosen per map, the record of that choice. A worker that
sees them at the path its cache folder gives (a shared filesystem) loads them from there
(``cache``); else the driver puts each file's bytes into Ray's object store once and a worker
writes them into its own cache folder, once per node, before its run looks for them
(``object-store``). The file names are the cache's own (digests of map and parameters), so the
run finds a cached kernel either way and builds nothing. Does not import ray.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..cache import default_cache_dir
from ..errors import SupsafeError
from ..safety.kernel import kernel_params
from ..safety.kernel_cache import choice_cache_path, kernel_cache_path
from ..safety.kernel_choice import DEFAULT_TARGET_COVERAGE
from ..track.maps import TrackMap

__all__ = ["KERNEL_TRANSFERS", "KernelFile", "cached_kernel_files", "kernel_files", "materialise", "missing_files",
           "worker_path"]

#: How kernels reach the workers: ``auto`` (``cache`` when every node sees the driver's files,
#: else ``object-store``), ``cache`` (a shared filesystem) or ``object-store`` (Ray's).
KERNEL_TRANSFERS = ("auto", "cache", "object-store")


@dataclass(frozen=True)
class KernelFile:
    """One file of the kernel cache that runs read."""

    name: str
    """Its name in the cache folder (the cache's digest of map and parameters)."""
    path: str
    """Where it is on the driver (absolute)."""
    size: int
    cache_dir: str | None = None
    """The cache folder the runs were told to use (``TrainConfig.kernel_cache_dir``); None: the
    :func:`~supsafe.cache.default_cache_dir` of the machine the run is on."""


def _file(path: Path, cache_dir: str | None) -> KernelFile:
    path = path.resolve()
    return KernelFile(path.name, str(path), path.stat().st_size, cache_dir)


def kernel_files(track_map: TrackMap, info: dict, cache_dir: str | None, kernel=None) -> list[KernelFile]:
    """The files of the kernel :func:`~supsafe.safety.kernel_cache.get_kernel` gave as ``info``
    (``kernel`` itself when its cache folder was not writable: it is saved to a temporary file, so
    that it can still be sent). ``cache_dir``: the folder the runs will look in (None: their default)."""
    files = []
    if info.get("path") is not None:
        files.append(_file(Path(info["path"]), cache_dir))
    elif kernel is not None:
        name = kernel_cache_path(track_map, kernel.params, cache_dir).name
        path = Path(tempfile.mkdtemp(prefix="supsafe-kernel-")) / name
        kernel.save(str(path))
        files.append(_file(path, cache_dir))
    if info.get("choice") is not None:
        record = choice_cache_path(track_map, kernel_params("robust"), DEFAULT_TARGET_COVERAGE, cache_dir)
        if record.is_file():
            files.append(_file(record, cache_dir))
    return files


def cached_kernel_files(track_map: TrackMap, params, cache_dir: str | None = None) -> list[KernelFile]:
    """The cached file of the kernel of ``track_map`` with ``params`` (``_core.KernelParams``), built
    before; none when it is not in the cache (then a worker that does not see this machine's cache
    builds it itself)."""
    path = kernel_cache_path(track_map, params, cache_dir)
    return [_file(path, cache_dir)] if path.is_file() else []


def worker_path(file: KernelFile) -> Path:
    """Where a run on this machine looks for ``file``: its cache folder (the run's own, or this
    machine's default) and the file's name."""
    root = Path(file.cache_dir) if file.cache_dir is not None else default_cache_dir()
    return root.expanduser() / file.name


def _present(path: Path, size: int) -> bool:
    try:
        return path.is_file() and path.stat().st_size == size
    except OSError:
        return False


def missing_files(files: list[KernelFile] | tuple[KernelFile, ...]) -> list[str]:
    """The names of ``files`` a run on this machine would not find in its cache folder (with their size)."""
    return [f.name for f in files if not _present(worker_path(f), f.size)]


def materialise(file: KernelFile, data: bytes) -> bool:
    """Write ``data`` (the file's bytes) into this machine's cache folder unless the file is already
    there; True when it was written. Atomic (a temporary name, then renamed): the runs of one node
    may do this at once."""
    target = worker_path(file)
    if _present(target, file.size):
        return False
    if len(data) != file.size:
        raise SupsafeError(f"kernel file {file.name}: {len(data)} bytes received, {file.size} expected")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{file.name}.", dir=target.parent)
    except OSError as exc:
        raise SupsafeError(f"kernel cache {target.parent} on {os.uname().nodename} is not writable "
                           f"({exc.strerror or exc}): set SUPSAFE_CACHE_DIR on the nodes to a writable one") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return True
