"""Where supsafe keeps what it builds and reuses: kernel files (safety.kernel_cache), extracted
centerlines (track.centerline_cache) and, in its ``tables`` folder, speed kernels' successor tables
(safety.kernel.TableCache), side by side in one folder."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_cache_dir"]


def default_cache_dir() -> Path:
    """``$SUPSAFE_CACHE_DIR``, else ``$XDG_CACHE_HOME/supsafe/kernels``, else ``~/.cache/supsafe/kernels``."""
    env = os.environ.get("SUPSAFE_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "supsafe" / "kernels"
