"""How long the garbage collector ran: a tick reads it to tell a collection from its own work."""

from __future__ import annotations

import gc
import time

__all__ = ["GcClock", "gc_clock"]


class GcClock:
    """Seconds the garbage collector has run in this process (any thread), from ``gc.callbacks``:
    a tick reads it at its start and end to know how much of its time was a collection."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.collections = 0
        self._start = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.seconds += time.perf_counter() - self._start
            self.collections += 1


_GC_CLOCK = GcClock()


def gc_clock() -> GcClock:
    """The process's :class:`GcClock`, installed in ``gc.callbacks`` on first use (about a
    microsecond per collection)."""
    if not any(cb is _GC_CLOCK for cb in gc.callbacks):
        gc.callbacks.append(_GC_CLOCK)
    return _GC_CLOCK
