"""TD3 checkpoints: the agent (networks, targets, Adam moments, step counter, RNG states, config,
observation/action sizes), optionally its replay buffer, and the training loop's own state
(``extra``: plain values such as the env-step counter), in one file.

Files are written atomically (temporary file + rename), so a run killed while saving keeps its
previous checkpoint, and read with ``torch.load(weights_only=True)``: loading never executes code
from the file. numpy arrays are stored as tensors for that reason.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import SupsafeError
from .replay_buffer import ReplayBuffer
from .td3 import TD3, TD3Config

__all__ = ["Checkpoint", "save_checkpoint", "load_checkpoint"]

_FORMAT = "supsafe-checkpoint"
_VERSION = 1


@dataclass
class Checkpoint:
    """What :func:`load_checkpoint` returns."""

    agent: TD3
    buffer: ReplayBuffer | None
    extra: dict


def _to_storable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return {"__ndarray__": torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, dict):
        return {k: _to_storable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_storable(v) for v in value)
    return value


def _from_storable(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {"__ndarray__"}:
            return value["__ndarray__"].numpy()
        return {k: _from_storable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_from_storable(v) for v in value)
    return value


def save_checkpoint(
    path: str | Path, agent: TD3, buffer: ReplayBuffer | None = None, extra: dict | None = None
) -> Path:
    """Write ``agent`` (and ``buffer``, ``extra``) to ``path``; returns the path. ``extra`` must hold
    plain values (numbers, strings, lists, dicts, numpy arrays, tensors)."""
    path = Path(path)
    if buffer is not None and (buffer.obs_dim, buffer.act_dim) != (agent.obs_dim, agent.act_dim):
        raise SupsafeError(
            f"checkpoint: buffer sizes obs {buffer.obs_dim} / action {buffer.act_dim} do not match the "
            f"agent's {agent.obs_dim} / {agent.act_dim}"
        )
    payload = {
        "format": _FORMAT,
        "version": _VERSION,
        "agent": agent.state_dict(),
        "buffer": None if buffer is None else _to_storable(buffer.state_dict()),
        "extra": _to_storable(dict(extra or {})),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load_checkpoint(
    path: str | Path, obs_dim: int | None = None, act_dim: int | None = None, **overrides: Any
) -> Checkpoint:
    """Read a checkpoint. ``obs_dim``/``act_dim``, when given (the environment's sizes), must match
    the checkpoint's, else :class:`SupsafeError` says which differs. ``overrides`` replace config
    fields that do not change the learned function (``device``, ``torch_threads``)."""
    path = Path(path)
    if not path.is_file():
        raise SupsafeError(f"checkpoint: no file at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
        raise SupsafeError(f"checkpoint: {path} is not a readable supsafe checkpoint ({exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise SupsafeError(f"checkpoint: {path} is not a supsafe checkpoint")
    if payload.get("version") != _VERSION:
        raise SupsafeError(f"checkpoint: {path} has version {payload.get('version')}, expected {_VERSION}")
    state = payload["agent"]
    for name, want in (("obs_dim", obs_dim), ("act_dim", act_dim)):
        if want is not None and state.get(name) != want:
            what = "observations" if name == "obs_dim" else "actions"
            raise SupsafeError(
                f"checkpoint: {path} was made for {what} of size {state.get(name)}, "
                f"but the environment has {want}"
            )
    allowed = {"device", "torch_threads"}
    if set(overrides) - allowed:
        raise SupsafeError(f"checkpoint: only {sorted(allowed)} can be overridden, got {sorted(overrides)}")
    config = TD3Config.from_dict({**state["config"], **overrides})
    agent = TD3(state["obs_dim"], state["act_dim"], config)
    agent.load_state_dict(state)
    buffer = None
    if payload.get("buffer") is not None:
        buffer = ReplayBuffer.from_state_dict(_from_storable(payload["buffer"]))
    return Checkpoint(agent=agent, buffer=buffer, extra=_from_storable(payload.get("extra") or {}))
