"""The local backend: a pool of worker processes on this machine (spawned, so each starts clean),
or this very process for one job — what ``reproduce sim`` always did."""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from .kernel_files import KernelFile
from .run_spec import Outcome, RunSpec, execute

__all__ = ["LocalBackend"]


class LocalBackend:
    """``jobs`` worker processes (default: the CPU count); 1 runs each task in this process."""

    name = "local"

    def __init__(self, jobs: int | None = None) -> None:
        self.jobs = jobs or os.cpu_count() or 1

    def describe(self) -> str:
        return "in this process" if self.jobs == 1 else f"on {self.jobs} local worker process(es)"

    def run(self, items: Sequence[tuple[RunSpec, str]],
            kernels: Sequence[KernelFile] = ()) -> Iterator[tuple[str, Outcome]]:
        del kernels  # the workers are on this machine: they read its kernel cache
        if self.jobs == 1 or len(items) <= 1:
            for spec, run_dir in items:
                yield spec.name, execute(spec.task, spec.payload, run_dir)
            return
        with ProcessPoolExecutor(min(self.jobs, len(items)), mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(execute, spec.task, spec.payload, run_dir): spec.name for spec, run_dir in items}
            for future in as_completed(futures):
                outcome: Outcome
                try:
                    outcome = future.result()
                except BrokenProcessPool as exc:  # a worker died (killed, out of memory): no row
                    outcome = {"ok": False, "row": None, "error": f"worker process died ({exc})", "traceback": None,
                               "where": {}, "wall_s": 0.0}
                yield futures[future], outcome
