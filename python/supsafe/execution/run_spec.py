"""What one run is, and how a worker runs it.

A :class:`RunSpec` names the task (a module-level function, ``"package.module:function"``, imported by
name in the worker: nothing but plain data crosses to a worker) and its payload (JSON-able). Its
:meth:`~RunSpec.digest` is what identifies a finished run in ``results.json``: the same task with the
same payload is the same run, whichever backend ran it and wherever its directory lies.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import socket
import time
import traceback
from dataclasses import dataclass, field
from typing import TypedDict

from ..errors import SupsafeError

__all__ = ["Outcome", "RunSpec", "execute", "resolve_task"]


@dataclass(frozen=True)
class RunSpec:
    """One run: ``task(payload, run_dir) -> row`` (a JSON-able dict), written into ``run_dir``."""

    name: str
    """Unique within its results file; also the name of the run's directory."""
    task: str
    """``"package.module:function"``, importable on every worker."""
    payload: dict = field(default_factory=dict)
    """The task's arguments (JSON-able); everything that determines the run's figures."""
    cost: float = 1.0
    """A relative size (e.g. training steps): the longest runs are dispatched first."""

    def digest(self) -> str:
        """A hash of the task and its payload (not of the name, the backend or the directory)."""
        text = json.dumps({"task": self.task, "payload": self.payload}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class Outcome(TypedDict):
    """What a backend gives back for one run."""

    ok: bool
    row: dict | None
    """The task's result (None when it failed)."""
    error: str | None
    """One line: the exception's type and message (None when it ran)."""
    traceback: str | None
    where: dict
    """Where it ran: ``host``, ``pid`` and, on Ray, ``node`` (the Ray node id)."""
    wall_s: float


def resolve_task(task: str):
    """The function ``"package.module:function"`` names."""
    module_name, sep, function_name = task.partition(":")
    if not sep or not module_name or not function_name:
        raise SupsafeError(f"a run's task must be 'package.module:function', got {task!r}")
    function = getattr(importlib.import_module(module_name), function_name, None)
    if not callable(function):
        raise SupsafeError(f"{task}: no such function")
    return function


def execute(task: str, payload: dict, run_dir: str, where: dict | None = None) -> Outcome:
    """Run one task in this process and return its outcome (the :class:`~supsafe.execution.backend.Outcome`
    fields): an exception of the task is caught here, so that one failed run never stops the others."""
    started = time.perf_counter()
    place = {"host": socket.gethostname(), "pid": os.getpid(), **(where or {})}
    try:
        row = resolve_task(task)(payload, run_dir)
    except Exception as exc:  # noqa: BLE001 - a failed run is reported, not raised (the others go on)
        message = " ".join(str(exc).split()) or type(exc).__name__
        return {"ok": False, "row": None, "error": f"{type(exc).__name__}: {message}",
                "traceback": traceback.format_exc(), "where": place, "wall_s": time.perf_counter() - started}
    return {"ok": True, "row": row, "error": None, "traceback": None, "where": place,
            "wall_s": time.perf_counter() - started}
