"""TD3 checkpoints: the agent (networks, targets, Adam moments, step counter, RNG states, config,
observation/action sizes), optionally its replay buffer, and the training loop's own state
(``extra``: plain values such as the env-step counter), in one file.

The agent writes the file (:meth:`supsafe.rl.td3.TD3.save`, through :mod:`supsafe.rl.serialization`:
atomic, read weights-only); this module reads all of it back. The dependency runs one way:
checkpoint -> td3 -> serialization.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SupsafeError
from .replay_buffer import ReplayBuffer
from .serialization import from_storable, load_state
from .td3 import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, TD3

__all__ = ["Checkpoint", "save_checkpoint", "load_checkpoint"]


@dataclass
class Checkpoint:
    """What :func:`load_checkpoint` returns."""

    agent: TD3
    buffer: ReplayBuffer | None
    extra: dict


def save_checkpoint(
    path: str | Path, agent: TD3, buffer: ReplayBuffer | None = None, extra: dict | None = None
) -> Path:
    """Write ``agent`` (and ``buffer``, ``extra``) to ``path``; returns the path. ``extra`` must hold
    plain values (numbers, strings, lists, dicts, numpy arrays, tensors)."""
    return agent.save(path, buffer=buffer, extra=extra)


def load_checkpoint(
    path: str | Path, obs_dim: int | None = None, act_dim: int | None = None, **overrides: Any
) -> Checkpoint:
    """Read a checkpoint. ``obs_dim``/``act_dim``, when given (the environment's sizes), must match
    the checkpoint's, else :class:`SupsafeError` says which differs. ``overrides`` replace config
    fields that do not change the learned function (``device``, ``torch_threads``)."""
    payload = load_state(path, kind=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION, what="checkpoint")
    agent = TD3.from_state_dict(payload.get("agent", {}), obs_dim, act_dim, source=Path(path), **overrides)
    buffer = None
    try:
        if payload.get("buffer") is not None:
            buffer = ReplayBuffer.from_state_dict(from_storable(payload["buffer"]))
        extra = from_storable(payload.get("extra") or {})
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:  # parts missing or mistyped
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())
        raise SupsafeError(f"checkpoint: {path} holds a damaged replay buffer or loop state ({detail})") from None
    if not isinstance(extra, dict):
        raise SupsafeError(f"checkpoint: {path} holds a damaged loop state (not a mapping)")
    return Checkpoint(agent=agent, buffer=buffer, extra=extra)
