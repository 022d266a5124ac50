"""The output folder of a set of runs: a new or empty folder is used; a folder holding the
``results.json`` of earlier runs is resumed (nothing deleted: the runner skips what is finished),
unless it is of another config; ``force`` clears it first, only of what the writer makes (as
:func:`~supsafe.output_dir.prepare_output_dir`)."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from ..errors import SupsafeError
from ..output_dir import prepare_output_dir
from .results_file import ResultsFile

__all__ = ["RESULTS_FILE", "prepare_resumable_dir"]

RESULTS_FILE = "results.json"


def prepare_resumable_dir(out: str | os.PathLike, known: Iterable[str], *, force: bool, kind: str,
                          same: dict | None = None, ignore: tuple = ()) -> Path:
    """``out`` ready for runs: cleared with ``force``, kept when it holds ``results.json`` (resumed),
    else it must be empty or missing. ``same``: top-level entries the earlier ``results.json`` must
    hold unchanged to be resumed (a study's config; ``ignore``: fields of those entries that may
    differ, e.g. the worker count) — else the folder is refused as another's."""
    out = Path(out)
    if not force and (out / RESULTS_FILE).is_file():
        earlier = ResultsFile(out / RESULTS_FILE).read()
        for key, value in (same or {}).items():
            if _without(earlier.get(key), ignore) != _without(json.loads(json.dumps(value, default=str)), ignore):
                raise SupsafeError(f"{out}: output directory exists and holds a {kind} of another {key} (use "
                                   f"--force to replace it, or another folder; the same {key} resumes it)")
        return out
    return prepare_output_dir(out, known, force=force, kind=kind,
                              exists_hint=f"use --force to replace it; a folder with a {RESULTS_FILE} is resumed")


def _without(value, fields: tuple):
    return {k: v for k, v in value.items() if k not in fields} if isinstance(value, dict) else value
