"""Numbers in the studies' markdown reports: one value, or mean [min, max] over seeds; "n/a" where
there is none."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["value_stats", "format_value", "format_stats"]


def value_stats(values: Iterable) -> tuple[float, float, float] | None:
    """(mean, min, max) of the finite values (None and NaN skipped); None when there are none."""
    vals = [v for v in values if v is not None and np.isfinite(v)]
    if not vals:
        return None
    return float(np.mean(vals)), float(np.min(vals)), float(np.max(vals))


def format_value(v, spec: str) -> str:
    """``format(v, spec)``, or "n/a" for None and non-finite floats."""
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def format_stats(s: tuple | None, spec: str = ".2f", pct: bool = False) -> str:
    """``mean [min, max]`` of :func:`value_stats`' result (``pct``: as percentages), "n/a" for None."""
    if s is None:
        return "n/a"
    spec = ".0%" if pct else spec
    return f"{format(s[0], spec)} [{format(s[1], spec)}, {format(s[2], spec)}]"
