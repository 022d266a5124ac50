"""Fixtures of the tests that drive the online trainer on the small shipped loop: import them by
name into a test module (`from lab17_fixtures import lab17_track, lab17_paper_kernel`) and its tests
receive `track` (lab17) and `kernel` (its paper-profile kernel, fast to build), once per module."""

import pytest

from supsafe import _core
from supsafe.safety.kernel import kernel_params
from supsafe.track.maps import load_map


@pytest.fixture(scope="module", name="track")
def lab17_track():
    return load_map("lab17")


@pytest.fixture(scope="module", name="kernel")
def lab17_paper_kernel(track):
    return _core.ViabilityKernel.build(track.grid, kernel_params("paper"))
