"""One execution layer for many runs (a study's, a sweep's): each run is a :class:`RunSpec`, run
on a backend (``local``: a process pool on this machine, the default; ``ray``: Ray tasks on a
cluster), recorded as a row of ``DIR/results.json`` and skipped when it is already there."""

from .backend import BACKENDS, Backend, Outcome, make_backend
from .local_backend import LocalBackend
from .results_file import ResultsFile
from .run_spec import RunSpec, execute
from .runner import RunnerReport, run_all

__all__ = ["BACKENDS", "Backend", "LocalBackend", "Outcome", "ResultsFile", "RunSpec", "RunnerReport", "execute",
           "make_backend", "run_all"]
