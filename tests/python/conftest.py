"""Shared fixtures. Tests that need ../shared (the paper's tracks, f1tenth_gym rollouts) skip with a
message when it is absent; .ci/run refuses to run without it, so CI never skips them silently."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not (SHARED / "maps").is_dir():
        pytest.skip(f"../shared not found at {SHARED}: reference tracks and rollouts unavailable")
    return SHARED


@pytest.fixture(scope="session")
def repo_dir() -> Path:
    return REPO
