"""The output folder of a set of runs: a new or empty folder is used, a folder holding the
``results.json`` of earlier runs is resumed (nothing deleted: the runner skips what is finished),
and ``force`` clears it first — only of what the writer makes, as :func:`~supsafe.output_dir.prepare_output_dir`."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ..output_dir import prepare_output_dir

__all__ = ["RESULTS_FILE", "prepare_resumable_dir"]

RESULTS_FILE = "results.json"


def prepare_resumable_dir(out: str | os.PathLike, known: Iterable[str], *, force: bool, kind: str) -> Path:
    """``out`` ready for runs: cleared with ``force``, kept when it holds ``results.json`` (resumed),
    else it must be empty or missing."""
    out = Path(out)
    if not force and (out / RESULTS_FILE).is_file():
        return out
    return prepare_output_dir(out, known, force=force, kind=kind,
                              exists_hint=f"use --force to replace it; a folder with a {RESULTS_FILE} is resumed")
