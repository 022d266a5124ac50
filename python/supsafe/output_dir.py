"""Output folders that ``--force`` may replace: a training run, a study, the demo.

:func:`prepare_output_dir` is the one rule for all of them: a folder that is empty or missing is
used as it is; a non-empty one is refused unless ``force``; with ``force`` it is cleared, but only
of the files the writer itself makes (``known``), and a folder that also holds anything else is
refused untouched — so ``--force`` with a wrong path never deletes unrelated files.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .errors import SupsafeError

__all__ = ["check_output_location", "prepare_output_dir"]


def prepare_output_dir(out: str | os.PathLike, known: Iterable[str], *, force: bool, kind: str,
                       exists_hint: str = "use --force to replace it") -> Path:
    """Make ``out`` an existing, writable, empty-or-cleared folder and return it.

    ``known``: the names (glob patterns, e.g. ``"eval*.json"``) of what this writer puts directly in
    the folder; ``kind`` names what the folder holds in messages ("run", "study", "demo");
    ``exists_hint``: what the refusal of a non-empty folder without ``force`` suggests. Raises
    :class:`SupsafeError` for a path that is a file, a folder that cannot be written, a non-empty
    folder without ``force``, or one holding names not in ``known``."""
    out = Path(out)
    patterns = tuple(known)
    if out.exists() and not out.is_dir():
        raise SupsafeError(f"{out}: exists and is not a directory")
    if out.is_dir():
        entries = list(out.iterdir())
        if entries:
            if not force:
                raise SupsafeError(f"{out}: output directory exists ({exists_hint})")
            unknown = [p.name for p in entries if not any(fnmatch.fnmatchcase(p.name, pat) for pat in patterns)]
            if unknown:
                raise SupsafeError(
                    f"{out}: --force only replaces a previous {kind}; it also holds {', '.join(sorted(unknown)[:5])}"
                )
            for p in entries:
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SupsafeError(f"{out}: cannot create the output directory ({exc.strerror or exc})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise SupsafeError(f"{out}: the output directory is not writable")
    return out


def check_output_location(path: str | os.PathLike) -> None:
    """Raise :class:`SupsafeError` unless a file or folder can be written at ``path``: its nearest
    existing ancestor must be a folder in which a file can really be created (tried with a probe
    file, removed at once — permission bits alone do not tell, e.g. for root or on /proc). Commands
    call it before any work, so that a bad ``-o`` fails at once instead of after the work."""
    p = Path(os.fspath(path))
    target = p if p.is_dir() else p.parent
    ancestor = target
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise SupsafeError(f"{p}: cannot write there: {ancestor} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".supsafe-probe-", dir=ancestor)
    except OSError as exc:
        raise SupsafeError(f"{p}: cannot write there: cannot create files in {ancestor} "
                           f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
