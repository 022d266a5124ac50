"""A centerline for a map that has none, made once and kept (``--extract-centerline``).

:func:`ensure_centerline` extracts the loop of a map without a centerline csv
(:func:`~supsafe.track.centerline_extraction.extract_centerline`, counter-clockwise, default start)
and writes it into the cache folder, beside the kernels
(:func:`~supsafe.track.maps.centerline_cache_path`: named by the map's content, not its path), not
beside the map, so a read-only map folder works. :func:`~supsafe.track.maps.load_map` finds it there
afterwards, so every later command on the same map (training, evaluation, the demo) drives the same
line without the option.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Union

from ..errors import SupsafeError, SupsafeWarning
from .centerline_extraction import extract_centerline, write_centerline_csv
from .maps import centerline_cache_path, load_map

__all__ = ["ensure_centerline"]

PathLike = Union[str, "os.PathLike[str]"]


def ensure_centerline(map_name_or_path: PathLike, *, binarize: str = "yaml", despeckle: int | None = None) -> tuple:
    """``(csv path, made)``: the map's own centerline csv or the cached extracted one (``made``
    False), else a new extraction written into the cache (``made`` True). ``despeckle`` is
    load_map's: the cache is keyed by the grid, so the later load must use the same value. Raises
    :class:`SupsafeError` when the map has no single loop or the cache folder cannot be written."""
    with warnings.catch_warnings():  # the command's own load_map that follows says them
        warnings.simplefilter("ignore", SupsafeWarning)
        track_map = load_map(map_name_or_path, binarize=binarize, despeckle=despeckle)
    if track_map.centerline_path is not None:
        return track_map.centerline_path, False
    centerline = extract_centerline(track_map)
    path = centerline_cache_path(track_map.grid)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SupsafeError(
            f"{path.parent}: cannot create the cache folder for the extracted centerline ({exc.strerror or exc}); "
            "set SUPSAFE_CACHE_DIR to a writable folder"
        ) from None
    write_centerline_csv(
        path, centerline,
        comment=f"x, y, w_right, w_left [m]: extracted from {track_map.yaml_path} (supsafe --extract-centerline)",
    )
    return Path(path), True
