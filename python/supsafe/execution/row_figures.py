"""What of a run's row must be the same wherever the run ran: the row less where and when it ran
(``execution``, ``spec_digest``, run directory paths, wall-clock times). Two backends' rows of one
run compare equal through :func:`run_figures`, bit for bit (floats as JSON writes them)."""

from __future__ import annotations

import json
from typing import Any

__all__ = ["run_figures"]

#: Keys (at any depth) that say where or when a run ran, not what it gave.
PLACE_AND_TIME_KEYS = frozenset({"execution", "spec_digest", "run_dir", "out_dir", "wall_s", "job_wall_s"})


def run_figures(row: dict) -> Any:
    """``row`` as JSON would read it back, without :data:`PLACE_AND_TIME_KEYS`."""
    return _strip(json.loads(json.dumps(row)))


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in PLACE_AND_TIME_KEYS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value
