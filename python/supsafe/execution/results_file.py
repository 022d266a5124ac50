"""``DIR/results.json`` as a record of runs: one row per finished run under ``"runs"`` (with the
digest of its :class:`~supsafe.execution.run_spec.RunSpec`), the failed ones under ``"failed"``,
beside whatever the caller keeps at the top level (a study's config). Rewritten atomically after
each run, so a crash or a preemption loses at most the runs still in flight."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from ..errors import SupsafeError

__all__ = ["ResultsFile"]


class ResultsFile:
    """The results file at ``path``."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    def read(self) -> dict:
        """The file's content; ``{}`` when there is none yet."""
        if not self.path.is_file():
            return {}
        try:
            document = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SupsafeError(f"{self.path}: cannot read the results of the previous runs ({exc}); "
                               "use --force to start again") from None
        if not isinstance(document, dict):
            raise SupsafeError(f"{self.path}: not a results file (use --force to start again)")
        return document

    def finished_rows(self) -> dict[str, dict]:
        """The rows of the runs finished before, by name."""
        runs = self.read().get("runs") or []
        return {row["name"]: row for row in runs if isinstance(row, dict) and "name" in row}

    def write(self, document: dict[str, Any]) -> None:
        """Replace the file (written to a temporary name, then renamed)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=self.path.parent)
        os.close(fd)
        try:
            Path(tmp).write_text(json.dumps(document, indent=2, default=_plain) + "\n", encoding="utf-8")
            os.replace(tmp, self.path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def _plain(value):
    """numpy scalars and arrays as JSON numbers and lists."""
    for attribute in ("tolist", "item"):
        if hasattr(value, attribute):
            return getattr(value, attribute)()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
