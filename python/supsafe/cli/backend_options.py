"""The options that choose where many runs go (`reproduce sim|real`, `sweep`): --backend, --address."""

from __future__ import annotations

import argparse

from ..execution.backend import BACKENDS, Backend, make_backend

BACKEND_HELP = ("where the runs go: local, a pool of worker processes here; ray, one Ray task per run (pip install "
                "'supsafe[ray]'), on the cluster at --address or on a local one started for the call; Ray always "
                "runs with token authentication (docs/scaling.md)")
ADDRESS_HELP = ("HOST:PORT of a running Ray cluster's head (--backend ray); its token must be here: RAY_AUTH_TOKEN, "
                "RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token (default: start a local cluster for the call)")


def add_backend_options(parser: argparse.ArgumentParser, default: str = "local") -> None:
    parser.add_argument("--backend", choices=BACKENDS, default=default, help=BACKEND_HELP + " (default: %(default)s)")
    parser.add_argument("--address", default=None, metavar="HOST:PORT", help=ADDRESS_HELP)


def backend_from_args(args: argparse.Namespace, jobs: int | None) -> Backend:
    """The backend the options name (``jobs``: local worker processes, or the local Ray cluster's CPUs)."""
    return make_backend(args.backend, jobs=jobs, address=args.address)
