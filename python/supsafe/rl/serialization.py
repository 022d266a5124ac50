"""Versioned state files: what the algorithm (:meth:`supsafe.rl.td3.TD3.save`) and the checkpoint
reader (:mod:`supsafe.rl.checkpoint`) both call, one way (as stable-baselines3's ``save_util``).

A state file is one ``torch.save`` of a dict ``{"format", "version", **payload}``. Files are written
atomically (a temporary file in the same folder, then ``os.replace``), so a process killed while
saving keeps the previous file, and read with ``torch.load(weights_only=True)``: loading never
executes code from the file. numpy arrays are stored as tensors for that reason
(:func:`to_storable` / :func:`from_storable`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import SupsafeError

__all__ = ["save_state", "load_state", "to_storable", "from_storable"]


def to_storable(value: Any) -> Any:
    """``value`` with every numpy array (in dicts, lists, tuples) wrapped as a tensor."""
    if isinstance(value, np.ndarray):
        return {"__ndarray__": torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, dict):
        return {k: to_storable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(to_storable(v) for v in value)
    return value


def from_storable(value: Any) -> Any:
    """The inverse of :func:`to_storable`."""
    if isinstance(value, dict):
        if set(value) == {"__ndarray__"}:
            return value["__ndarray__"].numpy()
        return {k: from_storable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(from_storable(v) for v in value)
    return value


def save_state(path: str | Path, payload: dict, *, kind: str, version: int) -> Path:
    """Write ``payload`` (tensors and plain values) to ``path`` atomically, tagged with ``kind``
    (the file's format name) and ``version``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        torch.save({"format": kind, "version": version, **payload}, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _one_line(exc: Exception) -> str:
    """torch.load's error as one line; its multi-paragraph weights-only report shrinks to the reason."""
    text = str(exc)
    if "WeightsUnpickler error:" in text:
        text = "damaged or not weights-only: " + text.split("WeightsUnpickler error:", 1)[1].split("Check the doc")[0]
    return " ".join(text.split())


def load_state(path: str | Path, *, kind: str, version: int, what: str) -> dict:
    """Read a file :func:`save_state` wrote with this ``kind`` and ``version``. ``what`` names the
    file in errors ("checkpoint"); a missing, unreadable or foreign file raises :class:`SupsafeError`."""
    path = Path(path)
    if not path.is_file():
        raise SupsafeError(f"{what}: no file at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means "not such a file"
        raise SupsafeError(f"{what}: {path} is not a readable supsafe {what} ({_one_line(exc)})") from None
    if not isinstance(payload, dict) or payload.get("format") != kind:
        raise SupsafeError(f"{what}: {path} is not a supsafe {what}")
    if payload.get("version") != version:
        raise SupsafeError(f"{what}: {path} has version {payload.get('version')}, expected {version}")
    return payload
