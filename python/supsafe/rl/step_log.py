"""The per-step log of a training run (``log.csv`` or ``log.jsonl`` in the run directory; ``log.mcap``,
a ROS 2 bag, is :mod:`supsafe.logs.mcap_step_log`'s): one row
per environment step, written in blocks and cut back on resume so that no step is lost or logged
twice."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import SupsafeError
from ..logs.mcap_step_log import read_bag_log
from .train_config import LOG_FORMATS

__all__ = ["LOG_COLUMNS", "StepLog", "read_log"]

#: Columns of the per-step log, in order (angles in rad, positions in m, the pose *after* the step).
LOG_COLUMNS = (
    "step",  # global environment step, 0-based
    "episode",  # learner episode (supervised: ends at each intervention)
    "agent_steer",  # steering the agent asked for [rad]
    "applied_steer",  # steering applied to the car [rad]
    "applied_speed",  # speed command applied [m/s]
    "intervened",  # 1 when the supervisor replaced the action
    "status",  # supervisor status: safe / intervened / no_safe_action / invalid_input ("" for the baseline)
    "reward",
    "terminated",
    "truncated",
    "collision",  # 1 when the car collided in this step
    "x",
    "y",
    "yaw",
    "speed",
    "laps",  # laps completed since the car was last reset
    "progress",  # arc length driven along the centerline since the car was last reset [m]
)


class StepLog:
    """Append-only per-step log (CSV with a header line, or JSON lines).

    Rows are buffered in memory and written by :meth:`flush`, which returns the file's byte length:
    a checkpoint stores it, and :meth:`open` with that offset cuts off whatever was written after
    the checkpoint (so a resumed run neither loses nor duplicates steps)."""

    def __init__(self, path: Path, fmt: str, offset: int | None = None) -> None:
        self.path = Path(path)
        self.fmt = fmt
        self._rows: list[str] = []
        if offset is None:
            self._fh = open(self.path, "w", encoding="utf-8", newline="")
            if fmt == "csv":
                self._fh.write(",".join(LOG_COLUMNS) + "\n")
        else:
            if not self.path.is_file():
                raise SupsafeError(f"{self.path}: the checkpoint's log is missing; cannot resume")
            size = self.path.stat().st_size
            if size < offset:
                raise SupsafeError(
                    f"{self.path}: the log is shorter ({size} bytes) than the checkpoint recorded ({offset}); "
                    "cannot resume without losing steps"
                )
            with open(self.path, "r+b") as fh:
                fh.truncate(offset)
            self._fh = open(self.path, "a", encoding="utf-8", newline="")

    def add(self, values: tuple) -> None:
        if self.fmt == "csv":
            self._rows.append(",".join(_fmt(v) for v in values))
        else:
            self._rows.append(json.dumps(dict(zip(LOG_COLUMNS, (_json_value(v) for v in values)))))

    def flush(self) -> int:
        if self._rows:
            self._fh.write("\n".join(self._rows) + "\n")
            self._rows.clear()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return self._fh.tell()

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(round(v, 6)) if math.isfinite(v) else "nan"
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


def _json_value(v):
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    return v


_INT_COLUMNS = {"step", "episode", "intervened", "terminated", "truncated", "collision", "laps"}


def read_log(path: str | Path) -> dict:
    """A run's per-step log as a dict of numpy arrays (``status`` as strings); a run logged as a bag
    (``log.mcap``) is read from its decisions."""
    path = Path(path)
    if path.is_dir():
        for fmt in LOG_FORMATS:
            candidate = path / f"log.{fmt}"
            if candidate.is_file():
                path = candidate
                break
        else:
            raise SupsafeError(f"{path}: no log.csv, log.jsonl or log.mcap in this run directory")
    if not path.is_file():
        raise SupsafeError(f"{path}: log not found")
    if path.suffix == ".mcap":
        return read_bag_log(path, LOG_COLUMNS)
    cols: dict[str, list] = {c: [] for c in LOG_COLUMNS}
    with open(path, encoding="utf-8") as fh:
        if path.suffix == ".csv":
            header = fh.readline().strip().split(",")
            if tuple(header) != LOG_COLUMNS:
                raise SupsafeError(f"{path}: unexpected log header {header}")
            for line in fh:
                parts = line.rstrip("\n").split(",")
                if len(parts) != len(LOG_COLUMNS):
                    raise SupsafeError(f"{path}: malformed log line {line.strip()!r}")
                for c, p in zip(LOG_COLUMNS, parts):
                    cols[c].append(p)
        else:
            for line in fh:
                if line.strip():
                    row = json.loads(line)
                    for c in LOG_COLUMNS:
                        cols[c].append(row[c])
    out = {}
    for c, values in cols.items():
        if c == "status":
            out[c] = np.array(values, dtype=str)
        elif c in _INT_COLUMNS:
            out[c] = np.array(values, dtype=np.int64)
        else:
            out[c] = np.array([np.nan if v in (None, "nan") else float(v) for v in values], dtype=np.float64)
    return out
