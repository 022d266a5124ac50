"""Bounded, preallocated per-tick records (the online trainer's and the real-time driver's logs)."""

from __future__ import annotations

import numpy as np

__all__ = ["Ring"]


class Ring:
    """The latest ``capacity`` rows of a fixed-width float64 record, with an optional float32
    observation row each. Preallocated (``np.empty``: the pages are touched as rows are written), so
    recording a tick allocates nothing the garbage collector tracks and memory stays bounded."""

    def __init__(self, capacity: int, width: int, obs_dim: int = 0) -> None:
        self.capacity = int(capacity)
        self.rows: np.ndarray = np.empty((self.capacity, int(width)), dtype=np.float64)
        self.obs: np.ndarray | None = np.empty((self.capacity, int(obs_dim)), dtype=np.float32) if obs_dim else None
        self.count = 0  #: rows written over the whole run

    def next_index(self) -> int:
        i = self.count % self.capacity
        self.count += 1
        return i

    def __len__(self) -> int:
        return min(self.count, self.capacity)

    def _order(self, a: np.ndarray) -> np.ndarray:
        if self.count <= self.capacity:
            return a[: self.count].copy()
        i = self.count % self.capacity
        return np.concatenate([a[i:], a[:i]])

    def ordered(self) -> np.ndarray:
        """The kept rows, oldest first (a copy)."""
        return self._order(self.rows)

    def ordered_obs(self) -> np.ndarray:
        if self.obs is None:
            raise ValueError("this ring keeps no observations (it was made with obs_dim=0)")
        return self._order(self.obs)

    def column(self, k: int) -> np.ndarray:
        """Column ``k`` of the kept rows (any order; for statistics)."""
        return self.rows[: len(self), k]
