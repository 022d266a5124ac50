"""Experience replay for off-policy agents (TD3).

Transitions live in one preallocated float32 array, one row per transition laid out as
``obs | action | reward | next_obs | terminated``. One row layout means a batch is sampled with a
single ``np.take`` into a caller-owned array (the agent keeps a torch tensor sharing that memory),
and the critic's input ``obs | action`` is a contiguous slice of each row — no concatenation.

Only ``terminated`` is stored: a transition that ended because the episode was *truncated* (time
limit, lap budget) still bootstraps from ``next_obs``; one that ended in a crash or a supervisor
intervention does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SupsafeError
from ..validation import positive_int

_FORMAT = "supsafe-replay-buffer"
_VERSION = 1


@dataclass(frozen=True)
class Batch:
    """A batch of transitions (numpy arrays or torch tensors, leading dimension = batch size).

    ``reward`` and ``terminated`` have shape [B, 1]; ``terminated`` is 1.0 where the episode ended in
    a terminal state (no bootstrap) and 0.0 otherwise (including truncation)."""

    obs: Any
    action: Any
    reward: Any
    next_obs: Any
    terminated: Any

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def __iter__(self):
        """``obs, action, reward, next_obs, terminated = batch``"""
        return iter((self.obs, self.action, self.reward, self.next_obs, self.terminated))


@dataclass(frozen=True)
class RowLayout:
    """Column slices of one stored row."""

    obs: slice
    action: slice
    reward: slice
    next_obs: slice
    terminated: slice
    width: int

    @staticmethod
    def of(obs_dim: int, act_dim: int) -> RowLayout:
        o, a = obs_dim, act_dim
        return RowLayout(
            obs=slice(0, o),
            action=slice(o, o + a),
            reward=slice(o + a, o + a + 1),
            next_obs=slice(o + a + 1, 2 * o + a + 1),
            terminated=slice(2 * o + a + 1, 2 * o + a + 2),
            width=2 * o + a + 2,
        )

    def split(self, rows: Any) -> Batch:
        """Views of ``rows`` ([B, width], numpy or torch) as a :class:`Batch`."""
        return Batch(
            rows[:, self.obs],
            rows[:, self.action],
            rows[:, self.reward],
            rows[:, self.next_obs],
            rows[:, self.terminated],
        )


class ReplayBuffer:
    """Fixed-capacity FIFO replay buffer with seeded uniform sampling.

    Parameters
    ----------
    obs_dim, act_dim:
        Sizes of the flat observation and action vectors.
    capacity:
        Number of transitions kept; the oldest are overwritten once full. Memory is
        ``capacity * (2 * obs_dim + act_dim + 2) * 4`` bytes, allocated lazily by the OS.
    seed:
        Seed of the sampling generator (``numpy.random.Generator``, PCG64); ``None`` draws one.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, seed: int | None = None) -> None:
        self.obs_dim = positive_int("replay buffer: obs_dim", obs_dim)
        self.act_dim = positive_int("replay buffer: act_dim", act_dim)
        self.capacity = positive_int("replay buffer: capacity", capacity)
        self.layout = RowLayout.of(self.obs_dim, self.act_dim)
        self._rows = np.zeros((self.capacity, self.layout.width), dtype=np.float32)
        self._ptr = 0  # next row to write
        self._size = 0
        self._rng = np.random.default_rng(seed)

    # ----------------------------------------------------------------------------------- adding
    def __len__(self) -> int:
        return self._size

    @property
    def full(self) -> bool:
        return self._size == self.capacity

    def add(self, obs, action, reward, next_obs, terminated) -> None:
        """Store one transition, or a batch when ``obs`` has a leading batch dimension.

        ``terminated`` is the gymnasium flag (true only for terminal states); pass ``truncated``
        transitions with ``terminated=False`` so that they bootstrap. Bad shapes or non-finite values
        raise :class:`SupsafeError` and store nothing."""
        o, a = self.obs_dim, self.act_dim
        obs = np.asarray(obs, dtype=np.float32)
        batched = obs.ndim == 2
        n = obs.shape[0] if batched else 1
        shapes = ((n, o), (n, a), (n,), (n, o), (n,)) if batched else ((o,), (a,), (), (o,), ())
        parts = []
        for name, value, shape in zip(
            ("obs", "action", "reward", "next_obs", "terminated"),
            (obs, action, reward, next_obs, terminated),
            shapes,
        ):
            arr = np.asarray(value, dtype=np.float32)
            if arr.shape != shape:
                # accept [n, 1] rewards/flags and scalar-like [1] for single transitions
                if arr.size == int(np.prod(shape)) and name in ("reward", "terminated", "action"):
                    arr = arr.reshape(shape)
                else:
                    raise SupsafeError(
                        f"replay buffer: {name} has shape {arr.shape}, expected {shape}"
                    )
            parts.append(arr.reshape(n, -1))
        rows = np.concatenate(parts, axis=1)
        if not np.isfinite(rows).all():
            raise SupsafeError("replay buffer: transition contains NaN or infinite values; not stored")
        self._write(rows)

    def _write(self, rows: np.ndarray) -> None:
        n = rows.shape[0]
        if n >= self.capacity:  # only the newest `capacity` rows survive
            rows = rows[n - self.capacity :]
            self._rows[:] = rows
            self._ptr = 0
            self._size = self.capacity
            return
        first = min(n, self.capacity - self._ptr)
        self._rows[self._ptr : self._ptr + first] = rows[:first]
        if first < n:
            self._rows[: n - first] = rows[first:]
        self._ptr = (self._ptr + n) % self.capacity
        self._size = min(self._size + n, self.capacity)

    # --------------------------------------------------------------------------------- sampling
    def sample_into(self, out: np.ndarray) -> None:
        """Fill ``out`` ([B, layout.width] float32, C-contiguous) with B rows drawn uniformly with
        replacement. The hot path of training: no allocation beyond the index array."""
        if self._size == 0:
            raise SupsafeError("replay buffer: cannot sample from an empty buffer")
        idx = self._rng.integers(0, self._size, out.shape[0])
        # mode="clip" skips numpy's bounds-check buffering; indices are in range by construction.
        np.take(self._rows, idx, axis=0, out=out, mode="clip")

    def sample(self, batch_size: int) -> Batch:
        """A freshly allocated :class:`Batch` of ``batch_size`` transitions."""
        rows = np.empty((positive_int("replay buffer: batch_size", batch_size), self.layout.width), np.float32)
        self.sample_into(rows)
        return self.layout.split(rows)

    def transitions(self) -> Batch:
        """All stored transitions, oldest first (copies)."""
        order = np.arange(self._ptr - self._size, self._ptr) % self.capacity
        return self.layout.split(self._rows[order])

    # ---------------------------------------------------------------------------- persistence
    def state_dict(self) -> dict:
        """Everything needed to continue bit-identically: rows at their positions, write pointer,
        size and the sampling generator's state. Arrays are numpy; values are plain Python."""
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "capacity": self.capacity,
            "size": self._size,
            "ptr": self._ptr,
            "rows": self._rows[: self._size].copy(),
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`. Refuses a state of other sizes or capacity (nothing changes)."""
        if not isinstance(state, dict) or state.get("format") != _FORMAT:
            raise SupsafeError("replay buffer: not a supsafe replay-buffer state")
        for key, mine in (("obs_dim", self.obs_dim), ("act_dim", self.act_dim)):
            if state[key] != mine:
                raise SupsafeError(
                    f"replay buffer: saved {key} is {state[key]}, this buffer has {mine}"
                )
        if state["capacity"] != self.capacity:
            raise SupsafeError(
                f"replay buffer: saved capacity is {state['capacity']}, this buffer has {self.capacity}"
            )
        rows = np.asarray(state["rows"], dtype=np.float32)
        size, ptr = int(state["size"]), int(state["ptr"])
        consistent = rows.shape == (size, self.layout.width) and 0 <= ptr < self.capacity
        if not consistent or size > self.capacity or (size < self.capacity and ptr != size):
            raise SupsafeError("replay buffer: saved state is inconsistent (rows, size, pointer)")
        rng = np.random.default_rng()
        rng.bit_generator.state = state["rng"]
        self._rows[:size] = rows
        self._rows[size:] = 0.0
        self._size, self._ptr, self._rng = size, ptr, rng

    @classmethod
    def from_state_dict(cls, state: dict) -> ReplayBuffer:
        if not isinstance(state, dict) or state.get("format") != _FORMAT:
            raise SupsafeError("replay buffer: not a supsafe replay-buffer state")
        buf = cls(state["obs_dim"], state["act_dim"], state["capacity"])
        buf.load_state_dict(state)
        return buf

    def save(self, path: str | Path) -> None:
        """Write the buffer alone as a ``.npz`` (the TD3 checkpoint embeds it instead)."""
        state = self.state_dict()
        meta = {k: v for k, v in state.items() if k != "rows"}
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, rows=state["rows"], meta=np.array(repr(meta)))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> ReplayBuffer:
        import ast

        path = Path(path)
        if not path.is_file():
            raise SupsafeError(f"replay buffer: no file at {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = ast.literal_eval(str(data["meta"]))
                rows = data["rows"]
        except (OSError, ValueError, KeyError, SyntaxError) as exc:
            raise SupsafeError(f"replay buffer: {path} is not a saved replay buffer ({exc})") from exc
        return cls.from_state_dict({**meta, "rows": rows})
