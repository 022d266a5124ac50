"""Runs a list of :class:`~supsafe.execution.run_spec.RunSpec` on a backend: skips the ones
``results.json`` already holds (same name, same digest, directory still there) unless ``force``,
dispatches the rest longest first, prints a line per finished run, records each row as it comes,
and keeps going past a failed run (reported with its error, left out of ``runs``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SupsafeError
from .backend import Backend
from .kernel_files import KernelFile
from .results_file import ResultsFile
from .run_spec import RunSpec

__all__ = ["RunnerReport", "run_all"]


@dataclass
class RunnerReport:
    """What :func:`run_all` did."""

    runs: list = field(default_factory=list)
    """The rows of every finished run, in the order of the specs (reused ones included)."""
    failed: list = field(default_factory=list)
    """``{"name", "spec_digest", "error", "where"}`` of each run that failed this time."""
    ran: int = 0
    reused: int = 0
    wall_s: float = 0.0


def run_all(specs: Sequence[RunSpec], run_dir_of: Callable[[RunSpec], Path], backend: Backend,
            results: ResultsFile, header: dict | None = None, *, force: bool = False,
            log: Callable[[str], None] = print, describe: Callable[[dict], str] | None = None,
            kernels: Sequence[KernelFile] = ()) -> RunnerReport:
    """Run ``specs`` (each into ``run_dir_of(spec)``) and keep ``results`` up to date: ``header``
    (e.g. the config) at the top, ``runs`` and ``failed`` rows below. ``describe(row)`` is the text
    of a finished run's progress line. ``kernels``: the kernel-cache files the runs read, built here
    (:func:`~supsafe.execution.train_task.prepare_kernels`), for the backend to share with its workers."""
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        raise SupsafeError(f"run names must be unique, repeated: {', '.join(duplicates[:5])}")
    header = dict(header or {})
    started = time.perf_counter()
    previous = {} if force else results.finished_rows()
    rows: dict[str, dict] = {}
    for spec in specs:
        row = previous.get(spec.name)
        if row is not None and row.get("spec_digest") == spec.digest() and Path(run_dir_of(spec)).is_dir():
            rows[spec.name] = row
    report = RunnerReport(reused=len(rows))
    todo = sorted((s for s in specs if s.name not in rows), key=lambda s: -s.cost)  # longest first
    if rows:
        log(f"{len(rows)} of {len(specs)} run(s) already finished ({results.path}); skipped (--force redoes them)")
    failed: dict[str, dict] = {}

    def save() -> None:
        results.write({**header, "runs": [rows[s.name] for s in specs if s.name in rows],
                       "failed": [failed[s.name] for s in specs if s.name in failed]})

    if not todo:
        save()
    by_name = {s.name: s for s in todo}
    log(f"{len(todo)} run(s) {backend.describe()}")
    items = [(s, str(Path(run_dir_of(s)).resolve())) for s in todo]
    for k, (name, outcome) in enumerate(backend.run(items, kernels), start=1):
        spec = by_name[name]
        where = _where(outcome.get("where") or {})
        if outcome["ok"] and isinstance(outcome["row"], dict):
            row = dict(outcome["row"], spec_digest=spec.digest(),
                       execution={"backend": backend.name, **(outcome.get("where") or {}), "wall_s": outcome["wall_s"]})
            rows[name] = row
            text = describe(row) if describe else f"done in {outcome['wall_s']:.0f} s"
            log(f"[{k}/{len(todo)}] {name}: {text}{where}")
        else:
            error = outcome.get("error") or "the task returned no row"
            failed[name] = {"name": name, "spec_digest": spec.digest(), "error": error,
                            "where": outcome.get("where") or {}}
            log(f"[{k}/{len(todo)}] {name}: FAILED: {error}{where}")
        save()
    report.ran = len(todo)
    report.runs = [rows[s.name] for s in specs if s.name in rows]
    report.failed = [failed[s.name] for s in specs if s.name in failed]
    report.wall_s = time.perf_counter() - started
    if failed:
        log(f"{len(failed)} run(s) failed (kept out of the results; a rerun tries them again): "
            + ", ".join(sorted(failed)[:5]) + (" ..." if len(failed) > 5 else ""))
    return report


def _where(place: dict) -> str:
    node = place.get("node")
    return f" [node {str(node)[:8]}]" if node else ""
