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


@pytest.fixture(scope="session")
def lab17_track():
    """The small shipped loop, as the online-trainer and real-time tests drive it."""
    from supsafe.maps import load_map

    return load_map("lab17")


@pytest.fixture(scope="session")
def lab17_paper_kernel(lab17_track):
    """lab17's paper-profile kernel (fast to build), built once per test session."""
    from supsafe import _core
    from supsafe.supervisor import kernel_params

    return _core.ViabilityKernel.build(lab17_track.grid, kernel_params("paper"))
