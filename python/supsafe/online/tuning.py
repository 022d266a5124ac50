"""What the real-time loop asks of the interpreter and the operating system (:class:`LoopTuning`),
applying it and undoing it (:class:`AppliedTuning`), and the loop's own garbage collection
(:func:`collect_after_tick`). The real-time driver and the ROS 2 node both use them."""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import math
import os
from dataclasses import asdict, dataclass

from ..errors import SupsafeError

__all__ = ["GC_MODES", "LoopTuning", "AppliedTuning", "collect_after_tick"]

#: ``auto``: Python's own collection thresholds (a collection can start inside a tick);
#: ``manual``: automatic collection off while the loop runs, the loop collects right after each
#: tick's command went out (the youngest generation every tick, older ones every 10 / 100 ticks).
GC_MODES = ("auto", "manual")


@dataclass(frozen=True)
class LoopTuning:
    """What the real-time loop asks of the interpreter and the operating system. Best effort: what
    cannot be applied here (no permission, not Linux) is reported by :meth:`RealtimeDriver.run`
    under ``tuning``, never raised."""

    spin_s: float = 0.002
    """The last part of each wait spins on the clock instead of sleeping: a sleeping CPU wakes up
    late (in a virtual machine especially)."""
    gc: str = "manual"
    """See :data:`GC_MODES`."""
    priority: int | None = 50
    """SCHED_FIFO priority (1-99) of the tick thread while the loop runs (needs root or
    CAP_SYS_NICE); None leaves the scheduling policy alone."""
    lock_memory: bool = True
    """``mlockall(MCL_CURRENT | MCL_FUTURE)`` while the loop runs: no page fault in a tick."""
    tick_cpu: int | None = None
    """Pin the tick thread to this CPU, and the trainer (worker thread or child process) to the
    others; None: no pinning."""
    trainer_nice: int = 10
    """Niceness of the trainer's worker thread or child process: the tick wins the CPU."""

    def validate(self) -> LoopTuning:
        if not (isinstance(self.spin_s, (int, float)) and not isinstance(self.spin_s, bool)
                and math.isfinite(self.spin_s) and 0.0 <= self.spin_s <= 0.05):
            raise SupsafeError(f"LoopTuning.spin_s must be in [0, 0.05] s, got {self.spin_s!r}")
        if self.gc not in GC_MODES:
            raise SupsafeError(f"LoopTuning.gc must be one of {GC_MODES}, got {self.gc!r}")
        if self.priority is not None and (isinstance(self.priority, bool) or not isinstance(self.priority, int)
                                          or not 1 <= self.priority <= 99):
            raise SupsafeError(f"LoopTuning.priority must be None or an integer in [1, 99], got {self.priority!r}")
        if self.tick_cpu is not None and (isinstance(self.tick_cpu, bool) or not isinstance(self.tick_cpu, int)
                                          or self.tick_cpu < 0):
            raise SupsafeError(f"LoopTuning.tick_cpu must be None or a CPU number, got {self.tick_cpu!r}")
        nice = self.trainer_nice
        if isinstance(nice, bool) or not isinstance(nice, int) or not 0 <= nice <= 19:
            raise SupsafeError(f"LoopTuning.trainer_nice must be an integer in [0, 19], got {self.trainer_nice!r}")
        return self

    @classmethod
    def plain(cls, **overrides) -> LoopTuning:
        """Nothing asked of the system: Python's collector, normal priority, no locking or
        pinning, the wait spinning its last 0.5 ms (the driver's behaviour before tuning existed)."""
        return cls(**{"spin_s": 0.0005, "gc": "auto", "priority": None, "lock_memory": False, "tick_cpu": None,
                      "trainer_nice": 0, **overrides})

    def to_dict(self) -> dict:
        return asdict(self)


def collect_after_tick(k: int) -> None:
    """The manual collection after tick ``k`` (:data:`GC_MODES`): the youngest generation every
    tick, the middle one every 10th, all of them every 100th (what was built before the loop is
    frozen out of the scans)."""
    gc.collect(2 if k % 100 == 99 else 1 if k % 10 == 9 else 0)


_MCL_CURRENT, _MCL_FUTURE = 1, 2


def _libc():
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


class AppliedTuning:
    """Applies a :class:`LoopTuning` to this thread (and the trainer's thread or process) and
    undoes it. ``applied``: what took effect, and why not where it did not."""

    def __init__(self, tuning: LoopTuning, trainer) -> None:
        self.tuning, self.trainer = tuning, trainer
        self.applied: dict = {}
        self._undo: list = []

    def __enter__(self) -> AppliedTuning:
        t, a = self.tuning, self.applied
        if t.gc == "manual":
            was = gc.isenabled()
            gc.disable()
            self._undo.append(lambda: gc.enable() if was else None)
        a["gc"] = t.gc
        trainer_ids = self._trainer_ids()
        if t.trainer_nice and trainer_ids:
            ok = []
            for tid in trainer_ids:
                try:
                    os.setpriority(os.PRIO_PROCESS, tid, t.trainer_nice)  # per thread on Linux
                    ok.append(tid)
                except (OSError, AttributeError) as exc:
                    a["trainer_nice_error"] = str(exc)
            a["trainer_nice"] = t.trainer_nice if ok else None
        if t.tick_cpu is not None:
            try:
                old = os.sched_getaffinity(0)
                cpus = set(old)
                if t.tick_cpu not in cpus:
                    raise OSError(f"CPU {t.tick_cpu} is not available to this process ({sorted(cpus)})")
                os.sched_setaffinity(0, {t.tick_cpu})
                self._undo.append(lambda: os.sched_setaffinity(0, old))
                others = (cpus - {t.tick_cpu}) or cpus
                for tid in trainer_ids:
                    os.sched_setaffinity(tid, others)
                a["tick_cpu"], a["trainer_cpus"] = t.tick_cpu, sorted(others) if trainer_ids else None
            except (OSError, AttributeError) as exc:
                a["tick_cpu"], a["tick_cpu_error"] = None, str(exc)
        if t.priority is not None:
            try:
                old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(t.priority))
                self._undo.append(lambda: os.sched_setscheduler(0, old_policy, old_param))
                a["sched_fifo"] = t.priority
            except (OSError, AttributeError) as exc:
                a["sched_fifo"], a["sched_fifo_error"] = None, str(exc)
        if t.lock_memory:
            libc = _libc()
            if libc is None or not hasattr(libc, "mlockall"):
                a["mlockall"], a["mlockall_error"] = False, "no libc mlockall"
            elif libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
                a["mlockall"], a["mlockall_error"] = False, os.strerror(ctypes.get_errno())
            else:
                a["mlockall"] = True
                self._undo.append(libc.munlockall)
        return self

    def _trainer_ids(self) -> list:
        return self.trainer.background_ids() if self.trainer is not None else []

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        while self._undo:
            try:
                self._undo.pop()()
            except OSError:
                pass
