"""The Ray backend: one Ray task per run, one CPU each, on the cluster at ``address`` or on a
local one started for the call. The only module of supsafe that imports ray (``pip install
supsafe[ray]``), and only when it runs.

Security: Ray runs here with token authentication only (``RAY_AUTH_MODE=token``): a mode set to
anything else is refused, an unset one is set to ``token`` for this process and the local cluster
it starts. Connecting to a cluster needs its token on this machine (``RAY_AUTH_TOKEN``, the file
``RAY_AUTH_TOKEN_PATH`` names, or ``~/.ray/auth_token``); a local cluster started here uses that
token, or Ray writes a new one to ``~/.ray/auth_token``. See docs/scaling.md.

Workers must import supsafe (installed on every node, or on a ``PYTHONPATH`` the nodes were
started with) and reach the output folder at the same path as this driver (a shared filesystem):
each task writes its run directory itself. The kernels are built here before any task is sent and
reach the workers as ``kernel_transfer`` says (:mod:`supsafe.execution.kernel_files`): ``cache``,
this driver's kernel cache on a shared filesystem (``SUPSAFE_CACHE_DIR`` is passed on to the
workers); ``object-store``, each file put into Ray's object store once and written by the workers
into their node's own cache folder; ``auto``, ``cache`` when a task on every node finds the files
where its runs will look for them, else ``object-store``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from ..cache import default_cache_dir
from ..errors import SupsafeError
from .kernel_files import KERNEL_TRANSFERS, KernelFile, materialise, missing_files
from .run_spec import Outcome, RunSpec, execute

__all__ = ["RayBackend", "require_token_auth", "worker_environment"]

#: A task whose worker or node died is tried again this many times (a run is deterministic and
#: rewrites its directory, so a retry gives the same row); an exception of the task is not retried.
MAX_RETRIES = 2

#: How long ``auto`` waits for the task on each node that looks for the kernel files [s]; a node
#: that does not answer in time gets the kernels through the object store.
PROBE_TIMEOUT_S = 120.0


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


def worker_environment(kernel_transfer: str = "cache") -> dict[str, str]:
    """What the workers need of this driver's environment: its kernel cache (as an absolute path:
    the kernels were built there) unless they get the kernels through the object store (then they
    keep their node's own cache folder), and, when set, where the paper's maps are."""
    env = {"SUPSAFE_CACHE_DIR": str(default_cache_dir().resolve())} if kernel_transfer == "cache" else {}
    if os.environ.get("SUPSAFE_SHARED_DIR"):
        env["SUPSAFE_SHARED_DIR"] = str(Path(os.environ["SUPSAFE_SHARED_DIR"]).resolve())
    return env


def _failed(error: str, where: dict) -> Outcome:
    return {"ok": False, "row": None, "error": error, "traceback": None, "where": where, "wall_s": 0.0}


def _execute_on_ray(task: str, payload: dict, run_dir: str, kernel_transfer: str,
                    shipped: Sequence[tuple[KernelFile, Any]]) -> Outcome:
    """The Ray task: the kernel files sent through the object store (``shipped``: each with its
    ObjectRef) written into this node's cache unless there already, then
    :func:`~supsafe.execution.run_spec.execute`, noting the node it ran on and how its kernels came."""
    import ray

    where = {"node": ray.get_runtime_context().get_node_id(), "kernel_transfer": kernel_transfer}
    written = 0
    try:
        for file, ref in shipped:
            if missing_files([file]):
                written += materialise(file, ray.get(ref))
    except SupsafeError as exc:
        return _failed(f"SupsafeError: {exc}", where)
    if shipped:
        where["kernel_files_written"] = written
    return execute(task, payload, run_dir, where=where)


def _missing_on_node(files: Sequence[KernelFile]) -> list[str]:
    """The probe task of ``auto``: the files a run on this node would not find (with ``cache``'s environment)."""
    return missing_files(list(files))


class RayBackend:
    """Runs on the Ray cluster at ``address`` (``HOST:PORT`` of its head), or on a local cluster of
    ``num_cpus`` CPUs (default: all) started for the call and stopped after it."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None,
                 env_vars: dict[str, Any] | None = None, kernel_transfer: str = "auto") -> None:
        if address is not None and (not isinstance(address, str) or not address.strip()):
            raise SupsafeError(f"--address must be HOST:PORT of a Ray head, got {address!r}")
        if kernel_transfer not in KERNEL_TRANSFERS:
            raise SupsafeError(f"unknown kernel transfer '{kernel_transfer}' "
                               f"(expected one of: {', '.join(KERNEL_TRANSFERS)})")
        self.address = address
        self.num_cpus = num_cpus
        self.kernel_transfer = kernel_transfer
        self.extra_env = {k: str(v) for k, v in (env_vars or {}).items()}
        """The caller's variables for the workers: they win over :func:`worker_environment`'s."""

    def env_vars(self, kernel_transfer: str) -> dict[str, str]:
        """The workers' environment when the kernels go by ``kernel_transfer`` (``cache`` or ``object-store``)."""
        return {**worker_environment(kernel_transfer), **self.extra_env}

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
        # The workers' environment is given per task: it depends on how the kernels go.
        options: dict[str, Any] = dict(include_dashboard=False, logging_level="warning", log_to_driver=False)
        if self.address is None:
            # Started for this call: its processes advertise the loopback address only.
            options.update(num_cpus=self.num_cpus, _node_ip_address="127.0.0.1")
        ray.init(address=self.address, **options)
        return ray

    def _choose_transfer(self, ray: Any, kernels: Sequence[KernelFile]) -> tuple[str, str]:
        """``cache`` or ``object-store``, and why."""
        if self.kernel_transfer != "auto":
            return self.kernel_transfer, "as asked"
        if not kernels:
            return "cache", "no kernel to send"
        if self.address is None:
            return "cache", "the cluster runs on this machine"
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        nodes = [n["NodeID"] for n in ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) >= 1]
        probe = ray.remote(num_cpus=0, max_retries=0)(_missing_on_node)
        refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(node, soft=False),
                              runtime_env={"env_vars": self.env_vars("cache")}).remote(list(kernels))
                for node in nodes]
        try:
            missing = ray.get(refs, timeout=PROBE_TIMEOUT_S)
        except (ray.exceptions.RayError, TimeoutError) as exc:
            return "object-store", f"a node did not answer whether it sees the kernel cache ({type(exc).__name__})"
        blind = [(node, names) for node, names in zip(nodes, missing) if names]
        if not blind:
            return "cache", f"all {len(nodes)} node(s) see the kernel cache"
        node, names = blind[0]
        return "object-store", (f"{len(blind)} of {len(nodes)} node(s) do not see the kernel cache (node {node[:8]}: "
                                f"no {names[0]} in its cache folder)")

    def run(self, items: Sequence[tuple[RunSpec, str]],
            kernels: Sequence[KernelFile] = ()) -> Iterator[tuple[str, Outcome]]:
        if not items:
            return
        ray = self._connect()
        try:
            transfer, why = self._choose_transfer(ray, kernels)
            shipped: list = []
            if transfer == "object-store":
                shipped = [(f, ray.put(Path(f.path).read_bytes())) for f in kernels]  # once, whatever the runs
            print(f"kernels to the workers: {transfer} ({why}; {len(kernels)} file(s))", file=sys.stderr, flush=True)
            remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_execute_on_ray).options(
                runtime_env={"env_vars": self.env_vars(transfer)})
            pending = {remote.remote(spec.task, spec.payload, run_dir, transfer, shipped): spec.name
                       for spec, run_dir in items}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    name = pending.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # the worker or its node died
                        message = " ".join(str(exc).split())[:300]
                        outcome = _failed(f"{type(exc).__name__}: {message}", {})
                    yield name, outcome
        finally:
            ray.shutdown()
