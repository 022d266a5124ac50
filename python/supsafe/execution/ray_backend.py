"""The Ray backend: one Ray task per run, one CPU each, on the cluster at ``address`` or on a
local one started for the call. The only module of supsafe that imports ray (``pip install
supsafe[ray]``), and only when it runs.

Security: Ray runs here with token authentication only (``RAY_AUTH_MODE=token``): a mode set to
anything else is refused, an unset one is set to ``token`` for this process and the local cluster
it starts. Connecting to a cluster needs its token on this machine (``RAY_AUTH_TOKEN``, the file
``RAY_AUTH_TOKEN_PATH`` names, or ``~/.ray/auth_token``); a local cluster started here uses that
token, or Ray writes a new one to ``~/.ray/auth_token``. See docs/scaling.md.

Workers must import supsafe (installed on every node, or on a ``PYTHONPATH`` the nodes were
started with) and reach the output folder and the kernel cache at the same paths as this driver (a
shared filesystem): each task writes its run directory itself, and the kernels are built here
before any task is sent (``SUPSAFE_CACHE_DIR`` is passed on to the workers).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from ..cache import default_cache_dir
from ..errors import SupsafeError
from .run_spec import Outcome, RunSpec, execute

__all__ = ["RayBackend", "require_token_auth", "worker_environment"]

#: A task whose worker or node died is tried again this many times (a run is deterministic and
#: rewrites its directory, so a retry gives the same row); an exception of the task is not retried.
MAX_RETRIES = 2


def require_token_auth(address: str | None) -> None:
    """Set ``RAY_AUTH_MODE=token`` (refusing any other mode) and, to join a cluster, check that a
    token is at hand — else Ray would retry the connection for a minute before failing."""
    mode = os.environ.get("RAY_AUTH_MODE")
    if mode is not None and mode.lower() != "token":
        raise SupsafeError(f"RAY_AUTH_MODE={mode}: supsafe uses Ray only with token authentication "
                           "(unset RAY_AUTH_MODE or set it to token)")
    os.environ["RAY_AUTH_MODE"] = "token"
    if address is None:
        return
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    default = Path.home() / ".ray" / "auth_token"
    if os.environ.get("RAY_AUTH_TOKEN") or (path and Path(path).is_file()) or (not path and default.is_file()):
        return
    where = f"the file RAY_AUTH_TOKEN_PATH names ({path}) does not exist" if path else f"{default} does not exist"
    raise SupsafeError(f"no Ray token to join the cluster at {address}: set RAY_AUTH_TOKEN or RAY_AUTH_TOKEN_PATH "
                       f"({where}); the head's token is printed by `ray get-auth-token` there")


def worker_environment() -> dict[str, str]:
    """What the workers need of this driver's environment: its kernel cache (as an absolute path:
    the kernels were built there) and, when set, where the paper's maps are."""
    env = {"SUPSAFE_CACHE_DIR": str(default_cache_dir().resolve())}
    if os.environ.get("SUPSAFE_SHARED_DIR"):
        env["SUPSAFE_SHARED_DIR"] = str(Path(os.environ["SUPSAFE_SHARED_DIR"]).resolve())
    return env


def _execute_on_ray(task: str, payload: dict, run_dir: str) -> Outcome:
    """The Ray task: :func:`~supsafe.execution.run_spec.execute`, noting the node it ran on."""
    import ray

    return execute(task, payload, run_dir, where={"node": ray.get_runtime_context().get_node_id()})


class RayBackend:
    """Runs on the Ray cluster at ``address`` (``HOST:PORT`` of its head), or on a local cluster of
    ``num_cpus`` CPUs (default: all) started for the call and stopped after it."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None,
                 env_vars: dict[str, Any] | None = None) -> None:
        if address is not None and (not isinstance(address, str) or not address.strip()):
            raise SupsafeError(f"--address must be HOST:PORT of a Ray head, got {address!r}")
        self.address = address
        self.num_cpus = num_cpus
        self.env_vars = {**worker_environment(), **{k: str(v) for k, v in (env_vars or {}).items()}}

    def describe(self) -> str:
        if self.address is None:
            return f"on a local Ray cluster ({self.num_cpus or os.cpu_count()} CPUs, token authentication)"
        return f"on the Ray cluster at {self.address} (token authentication)"

    def _connect(self) -> Any:
        require_token_auth(self.address)
        try:
            import ray
        except ImportError:
            raise SupsafeError("--backend ray needs Ray: pip install 'supsafe[ray]'") from None
        runtime_env = {"env_vars": self.env_vars} if self.env_vars else None
        options: dict[str, Any] = dict(include_dashboard=False, logging_level="warning", log_to_driver=False,
                                       runtime_env=runtime_env)
        if self.address is None:
            # Started for this call: its processes advertise the loopback address only.
            options.update(num_cpus=self.num_cpus, _node_ip_address="127.0.0.1")
        ray.init(address=self.address, **options)
        return ray

    def run(self, items: Sequence[tuple[RunSpec, str]]) -> Iterator[tuple[str, Outcome]]:
        if not items:
            return
        ray = self._connect()
        try:
            remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_execute_on_ray)
            pending = {remote.remote(spec.task, spec.payload, run_dir): spec.name for spec, run_dir in items}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    name = pending.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # the worker or its node died
                        message = " ".join(str(exc).split())[:300]
                        outcome = {"ok": False, "row": None, "error": f"{type(exc).__name__}: {message}",
                                   "traceback": None, "where": {}, "wall_s": 0.0}
                    yield name, outcome
        finally:
            ray.shutdown()
