"""The kernel sliced along the track: on a square loop whose four straights head 0, 90, 180 and 270
degrees, a kernel with a known number of safe steering bins per heading bin gives exactly that share
on each straight; a real (coarse) kernel's slice is its own safe_array at the track heading; the
figure and `supsafe kernel show --along-track`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from square_loop_map import CORRIDOR, ORIGIN, SIDE, write_square_loop
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.safety.along_track import kernel_along_track
from supsafe.safety.kernel import build_kernel
from supsafe.studies.plots import plot_kernel_along_track
from supsafe.track.maps import load_map


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return load_map(write_square_loop(tmp_path_factory.mktemp("loop")), require_centerline=True)


@pytest.fixture(scope="module")
def coarse_kernel(loop):
    """A real robust kernel of the loop, coarse enough to build in a third of a second, yet not empty."""
    return build_kernel(loop, "robust", cells_per_metre=20, headings=41, modes=5, heading_splits=2)


class _Params:
    def to_dict(self):
        return {"profile": "robust"}


class StraightsKernel:
    """A kernel-shaped object: safe_array(steer_bin=s)[..., h] is True where s < SAFE_BINS[h], on every cell."""

    cell_size = 0.1
    headings = 24
    steer_bins = 5
    params = _Params()

    def __init__(self, track_map):
        grid = track_map.grid
        self.nx, self.ny = round(grid.nx * grid.resolution / self.cell_size), round(grid.ny * grid.resolution / 0.1)
        self.origin = tuple(grid.origin)
        self.map_hash = grid.hash
        self.bbox = (0, 0, self.nx, self.ny)
        # Straights heading 0, 90, 180, 270 degrees are bins 0, 6, 12, 18: 5, 3, 1 and 0 safe bins;
        # every other bin 4, so a heading one bin off shows.
        self.safe_bins = np.full(self.headings, 4)
        self.safe_bins[[0, 6, 12, 18]] = [5, 3, 1, 0]

    def safe_array(self, steer_bin, crop=False):
        layer = steer_bin < self.safe_bins  # [headings]
        return np.broadcast_to(layer, (self.nx, self.ny, self.headings)).copy()


def _cells_in(along, x0, x1, y0, y1):
    """Slice entries whose cell centre lies in the world box (well inside one straight)."""
    x, y = along.xy[:, 0] - ORIGIN[0], along.xy[:, 1] - ORIGIN[1]
    return (x > x0) & (x < x1) & (y > y0) & (y < y1)


def test_each_straight_gets_the_share_of_its_heading(loop):
    along = kernel_along_track(StraightsKernel(loop), loop)
    assert along.bins == 5
    straights = {  # box inside each straight, away from the corners: expected share
        "bottom, heading 0": ((2.5, 5.5, 0.2, 1.8), 1.0),
        "right, heading 90": ((6.2, 7.8, 2.5, 5.5), 0.6),
        "top, heading 180": ((2.5, 5.5, 6.2, 7.8), 0.2),
        "left, heading 270": ((0.2, 1.8, 2.5, 5.5), 0.0),
    }
    for what, (box, share) in straights.items():
        inside = _cells_in(along, *box)
        assert inside.sum() > 300, what  # 3 m x ~1.8 m of 0.1 m cells
        assert np.allclose(along.fraction[inside], share), what
    # Only track cells are sliced: none in the block inside the loop, none on the frame.
    x, y = along.xy[:, 0] - ORIGIN[0], along.xy[:, 1] - ORIGIN[1]
    assert not np.any((x > CORRIDOR + 0.1) & (x < SIDE - CORRIDOR - 0.1) & (y > CORRIDOR + 0.1)
                      & (y < SIDE - CORRIDOR - 0.1))
    assert x.min() > 0.1 and y.min() > 0.1
    img = along.image()
    assert img.shape == (80, 80) and np.isnan(img[40, 40]) and img[40, 10] == pytest.approx(1.0)


def test_profile_and_thinnest_follow_the_straights(loop):
    along = kernel_along_track(StraightsKernel(loop), loop)
    prof = along.profile(bin_m=0.5)
    assert prof["edges"][-1] == pytest.approx(along.track_length)
    straight = SIDE - CORRIDOR  # each straight's length along the centerline
    mid = (prof["s"] > 1.5) & (prof["s"] < 3.9)  # the bottom straight, where no cell is nearer a corner
    assert mid.sum() == 5
    assert np.allclose(prof["safe_width"][mid], prof["track_width"][mid])  # all of it safe
    assert np.all(np.abs(prof["track_width"][mid] - (CORRIDOR - 0.1)) < 0.05)  # the corridor less its frame
    thin = along.thinnest()
    assert thin["safe_width"] == 0.0 and thin["x"] - ORIGIN[0] < CORRIDOR  # on the left straight
    assert 3 * straight < thin["s"] < 4 * straight


def test_a_real_kernels_slice_is_its_safe_array_at_the_track_heading(loop, coarse_kernel):
    kernel = coarse_kernel
    along = kernel_along_track(kernel, loop)
    per = np.stack([kernel.safe_array(steer_bin=s) for s in range(kernel.steer_bins)], axis=3)
    expected = per[along.i, along.j, along.heading_bin].mean(axis=1)
    assert np.array_equal(along.fraction, expected)
    assert 0.0 < along.fraction.mean() < 1.0 and along.any_safe.any()
    # The heading bin is the one nearest the track direction there (within half a bin).
    bottom = _cells_in(along, 2.5, 5.5, 0.2, 1.8)
    centres = np.array([kernel.heading_center(int(h)) for h in along.heading_bin[bottom]])
    assert np.all(np.abs(np.angle(np.exp(1j * centres))) <= math.pi / kernel.headings + 1e-9)


def test_another_map_or_no_centerline_is_refused(loop, tmp_path):
    kernel = StraightsKernel(loop)
    kernel.map_hash += 1
    with pytest.raises(SupsafeError, match="not built for map 'loop'"):
        kernel_along_track(kernel, loop)
    bare = write_square_loop(tmp_path, "bare")
    (tmp_path / "bare_centerline.csv").unlink()
    track = load_map(bare)
    with pytest.raises(SupsafeError, match="has no centerline"):
        kernel_along_track(StraightsKernel(track), track)


def test_figure_and_cli(loop, coarse_kernel, tmp_path, capsys):
    png = plot_kernel_along_track(StraightsKernel(loop), loop, tmp_path / "along.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000

    coarse_kernel.save(str(tmp_path / "loop.kernel"))
    args = ["kernel", "show", str(tmp_path / "loop.kernel"), "--map", str(loop.yaml_path), "-o"]
    assert main([*args, str(tmp_path / "cli.png"), "--along-track"]) == 0
    out = capsys.readouterr().out
    assert "of the track's cells have a safe steering bin at the track direction" in out and "thinnest at" in out
    assert (tmp_path / "cli.png").stat().st_size > 10_000
    assert main([*args, str(tmp_path / "both.png"), "--along-track", "--headings", "0"]) == 2
    assert "not both" in capsys.readouterr().err and not (tmp_path / "both.png").exists()
    assert main([*args, str(tmp_path / "headings.png"), "--headings", "0,90"]) == 0  # the world headings as before
    assert (tmp_path / "headings.png").stat().st_size > 10_000
