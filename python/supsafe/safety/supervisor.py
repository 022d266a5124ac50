"""The safety supervisor from Python: a :class:`supsafe._core.Supervisor` over a map's viability
kernel (built, or reused from the on-disk cache of :mod:`supsafe.safety.kernel_cache`)."""

from __future__ import annotations

import os
from typing import Union

from .. import _core
from ..errors import SupsafeError
from ..track.maps import load_map, missing_centerline_hint
from .kernel import load_kernel
from .kernel_cache import get_kernel
from .kernel_choice import empty_kernel_message

__all__ = ["make_supervisor"]

PathLike = Union[str, "os.PathLike[str]"]


def make_supervisor(
    track_map,
    kernel=None,
    *,
    profile: str = "robust",
    cache_dir: PathLike | None = None,
    params=None,
    supervisor_params=None,
):
    """A :class:`supsafe._core.Supervisor` for ``track_map`` (a :class:`~supsafe.track.maps.TrackMap`, or a
    map name/path).

    ``kernel`` is ``None`` (build or reuse the cached kernel of ``profile``/``params``; for the robust
    profile without ``params``, the modes and speed chosen for the map), a kernel
    file path (loaded and checked against the map), or a :class:`~supsafe._core.ViabilityKernel`.
    ``supervisor_params`` defaults to the check matching the kernel's profile. The kernel's safe set
    must not be empty: a supervisor over an empty kernel could only ever stop the car."""
    if not hasattr(track_map, "grid"):
        track_map = load_map(track_map, require_centerline=True)
    if track_map.centerline is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: the supervisor's fallback needs one; "
                           + missing_centerline_hint(track_map.yaml_path))
    if kernel is None:
        kernel, _ = get_kernel(track_map, params, profile=profile, cache_dir=cache_dir)
    elif isinstance(kernel, (str, os.PathLike)):
        kernel = load_kernel(kernel, track_map)
    elif not isinstance(kernel, _core.ViabilityKernel):
        raise SupsafeError(f"kernel must be None, a path or a ViabilityKernel, got {type(kernel).__name__}")
    if kernel.stats["safe_states"] == 0:
        # Say where and what would help; never point at the paper profile (unsound: its own audit
        # finds states with no safe continuation).
        raise SupsafeError(f"{empty_kernel_message(kernel, track_map)}: a supervisor with it could only stop the car")
    if supervisor_params is None:
        supervisor_params = _core.SupervisorParams.for_kernel(kernel.params)
    return _core.Supervisor(kernel, track_map.centerline, supervisor_params)
