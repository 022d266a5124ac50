"""The backends a set of runs can go to, and what each gives back per run."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, Protocol

from ..errors import SupsafeError
from .kernel_files import KERNEL_TRANSFERS, KernelFile
from .run_spec import Outcome, RunSpec

__all__ = ["BACKENDS", "Backend", "Outcome", "make_backend"]

BACKENDS = ("local", "ray")


class Backend(Protocol):
    """Runs tasks; yields ``(name, outcome)`` as each run ends, in any order."""

    name: str

    def describe(self) -> str:
        """One line for the log: where the runs go."""
        ...

    def run(self, items: Sequence[tuple[RunSpec, str]],
            kernels: Sequence[KernelFile] = ()) -> Iterator[tuple[str, Outcome]]:
        """Run each ``(spec, run_dir)``; never raises for a failed run (its outcome says so).
        ``kernels``: the kernel-cache files the runs read, for workers that do not see this machine's cache."""
        ...


def make_backend(name: str = "local", *, jobs: int | None = None, address: str | None = None,
                 env_vars: dict[str, Any] | None = None, kernel_transfer: str = "auto") -> Backend:
    """``local``: a pool of ``jobs`` processes here (1: in this process); ``ray``: Ray tasks on the
    cluster at ``address`` (None: a local one started for the call, ``jobs`` CPUs), the kernels
    reaching the workers as ``kernel_transfer`` says (:data:`~supsafe.execution.kernel_files.KERNEL_TRANSFERS`)."""
    if kernel_transfer not in KERNEL_TRANSFERS:
        raise SupsafeError(f"unknown kernel transfer '{kernel_transfer}' "
                           f"(expected one of: {', '.join(KERNEL_TRANSFERS)})")
    if name == "local":
        if address is not None:
            raise SupsafeError("--address is for --backend ray (the local backend runs on this machine)")
        if kernel_transfer != "auto":
            raise SupsafeError("--kernel-transfer is for --backend ray (local workers read this machine's cache)")
        from .local_backend import LocalBackend

        return LocalBackend(jobs)
    if name == "ray":
        from .ray_backend import RayBackend  # imports ray only when it runs

        return RayBackend(address=address, num_cpus=jobs, env_vars=env_vars, kernel_transfer=kernel_transfer)
    raise SupsafeError(f"unknown backend '{name}' (expected one of: {', '.join(BACKENDS)})")
