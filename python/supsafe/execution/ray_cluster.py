"""A Ray cluster on this machine, started and stopped through the ``ray`` command (head, and
optionally worker nodes joined with ``ray start --address``): for the tests, the benchmark and
trying ``--backend ray --address`` out. Token authentication on (``RAY_AUTH_MODE=token``), with a
fresh token in a private file of the cluster's own folder; the nodes advertise 127.0.0.1. Does not
import ray; stops only the processes it started (each node is started in its own process group).
"""

from __future__ import annotations

import os
import secrets
import shlex
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from ..errors import SupsafeError

__all__ = ["LocalRayCluster", "can_hide_folders"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _package_paths() -> list[str]:
    """Absolute folders that make ``import supsafe`` (and its extension) work here, for the nodes'
    workers: theirs is another working directory."""
    import supsafe
    from supsafe import _core

    paths = [str(Path(supsafe.__file__).resolve().parents[1]), str(Path(_core.__file__).resolve().parents[1])]
    paths += [str(Path(p).resolve()) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return list(dict.fromkeys(paths))


class LocalRayCluster:
    """``with LocalRayCluster(head_cpus=2) as cluster:`` a head of ``head_cpus`` CPUs, plus
    :meth:`add_worker` nodes; :attr:`address` to connect to, :attr:`env` for a driver (the token
    variables and ``PYTHONPATH``)."""

    def __init__(self, head_cpus: int = 2, *, ray_command: str = "ray", start_timeout_s: float = 60.0,
                 token_file: str | os.PathLike | None = None) -> None:
        self.head_cpus = head_cpus
        self.ray = shutil.which(ray_command)
        if self.ray is None:
            raise SupsafeError("the `ray` command is not installed (pip install 'supsafe[ray]')")
        self.start_timeout_s = start_timeout_s
        # Short: Ray's unix sockets live under it, and a socket path has at most 107 characters.
        self.root = Path(tempfile.mkdtemp(prefix="ssray-", dir="/tmp"))
        # A driver process keeps the first token Ray read: one that joins several clusters gives their
        # token_file (an existing private file holding a token), the same for all.
        token = Path(token_file) if token_file is not None else self.root / "auth_token"
        if token_file is None:
            fd = os.open(token, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as fh:
                fh.write(secrets.token_hex(32))
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token),
                    "PYTHONPATH": os.pathsep.join(_package_paths()), "RAY_USAGE_STATS_ENABLED": "0"}
        self.env.pop("RAY_AUTH_TOKEN", None)
        self.nodes: list[subprocess.Popen] = []

    def _start(self, args: list[str], log_name: str, ready: str, prefix: Sequence[str] = ()) -> None:
        common = ["--block", "--node-ip-address", "127.0.0.1", "--disable-usage-stats",
                  "--object-store-memory", str(100 * 1024 * 1024)]
        with open(self.root / log_name, "w") as log:  # the node keeps its own descriptor
            node = subprocess.Popen([*prefix, str(self.ray), "start", *args, *common], env=self.env, stdout=log,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        self.nodes.append(node)
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            text = (self.root / log_name).read_text(errors="replace")
            if ready in text:
                return
            if node.poll() is not None:
                raise SupsafeError(f"ray start {' '.join(args[:2])} exited {node.returncode}: {text[-1500:]}")
            time.sleep(0.2)
        raise SupsafeError(f"ray start {' '.join(args[:2])}: not up after {self.start_timeout_s:.0f} s")

    def start(self) -> LocalRayCluster:
        self._start(["--head", "--port", str(self.port), "--num-cpus", str(self.head_cpus),
                     "--include-dashboard=false", "--temp-dir", str(self.root / "tmp")], "head.log",
                    "Ray runtime started")
        return self

    def add_worker(self, cpus: int = 1, hidden: Sequence[str | os.PathLike] = ()) -> None:
        """A second node joining the head (``ray start --address``), as a worker machine would.
        ``hidden``: folders this node does not see, as a machine without the driver's filesystem
        (each covered by an empty tmpfs in a mount namespace of the node's own; needs root and
        ``unshare``, see :func:`can_hide_folders`)."""
        prefix: list[str] = []
        if hidden:
            mounts = " && ".join(f"mount -t tmpfs supsafe-hidden {shlex.quote(str(Path(d).resolve()))}" for d in hidden)
            prefix = ["unshare", "--mount", "--propagation", "private", "sh", "-c", f'{mounts} && exec "$@"', "sh"]
        self._start(["--address", self.address, "--num-cpus", str(cpus)], f"worker{len(self.nodes)}.log",
                    "Ray runtime started", prefix)

    def stop(self, grace_s: float = 5.0) -> None:
        """Stop every node this object started (its whole process group), workers first."""
        for node in reversed(self.nodes):
            _stop_group(node, grace_s)
        self.nodes.clear()
        shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> LocalRayCluster:
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc) -> None:
        self.stop()


def can_hide_folders() -> bool:
    """Whether :meth:`LocalRayCluster.add_worker` can hide folders from a node here (root, ``unshare``
    and tmpfs mounts allowed)."""
    if shutil.which("unshare") is None:
        return False
    probe = tempfile.mkdtemp(prefix="ssray-hide-")
    try:
        done = subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c",
                               f"mount -t tmpfs supsafe-hidden {shlex.quote(probe)}"], capture_output=True, timeout=10)
        return done.returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        os.rmdir(probe)


def _stop_group(node: subprocess.Popen, grace_s: float) -> None:
    try:
        os.killpg(node.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline:
        try:
            os.killpg(node.pid, 0)
        except ProcessLookupError:
            break
        node.poll()
        time.sleep(0.2)
    else:
        try:
            os.killpg(node.pid, signal.SIGKILL)  # gcs_server may ignore SIGTERM for a while
        except ProcessLookupError:
            pass
    try:
        node.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass
