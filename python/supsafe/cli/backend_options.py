"""The options that choose where many runs go (`reproduce sim|real|speed`, `sweep`): --backend, --address,
--kernel-transfer."""

from __future__ import annotations

import argparse

from ..execution.backend import BACKENDS, Backend, make_backend
from ..execution.kernel_files import KERNEL_TRANSFERS

BACKEND_HELP = ("where the runs go: local, a pool of worker processes here; ray, one Ray task per run (pip install "
                "'supsafe[ray]'), on the cluster at --address or on a local one started for the call; Ray always "
                "runs with token authentication (docs/scaling.md)")
ADDRESS_HELP = ("HOST:PORT of a running Ray cluster's head (--backend ray); its token must be here: RAY_AUTH_TOKEN, "
                "RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token (default: start a local cluster for the call)")

KERNEL_TRANSFER_HELP = ("how the kernels, built once here, reach the Ray workers: cache, this machine's kernel cache "
                        "(SUPSAFE_CACHE_DIR) on a filesystem every node sees at the same path; object-store, each "
                        "kernel file put into Ray's object store once and written into every node's own cache; auto, "
                        "cache when a task on every node finds the files, else object-store")


def add_backend_options(parser: argparse.ArgumentParser, default: str = "local") -> None:
    parser.add_argument("--backend", choices=BACKENDS, default=default, help=BACKEND_HELP + " (default: %(default)s)")
    parser.add_argument("--address", default=None, metavar="HOST:PORT", help=ADDRESS_HELP)
    parser.add_argument("--kernel-transfer", choices=KERNEL_TRANSFERS, default="auto",
                        help=KERNEL_TRANSFER_HELP + " (default: %(default)s; --backend ray only)")


def backend_from_args(args: argparse.Namespace, jobs: int | None) -> Backend:
    """The backend the options name (``jobs``: local worker processes, or the local Ray cluster's CPUs)."""
    return make_backend(args.backend, jobs=jobs, address=args.address, kernel_transfer=args.kernel_transfer)
