"""The narrow test tracks: each loads as a map with a centerline, is as narrow as it says, keeps the
gaps its boxes leave, and starts at the origin facing +x."""

from __future__ import annotations

import math

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.track.maps import load_map
from supsafe.track.narrow import (
    MIN_GAP,
    NARROW_TRACKS,
    Box,
    hairpin_loop,
    hallway_loop,
    make_narrow_track,
    write_narrow_tracks,
)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("narrow")
    return {p.stem: load_map(p, require_centerline=True) for p in write_narrow_tracks(out)}


def test_every_track_loads_with_a_centerline_inside_its_free_space(written):
    assert set(written) == set(NARROW_TRACKS)
    for name, track in written.items():
        c = track.centerline_array
        if name.startswith("room"):  # starts as an extracted centerline does: nearest the world origin
            assert np.hypot(*c[0, :2]) < 0.05 and abs(track.centerline.heading_at(0.0) + math.pi / 2) < 0.3, name
        else:
            assert np.allclose(c[0, :2], 0.0, atol=1e-6), name
            assert abs(track.centerline.heading_at(0.0)) < 0.05, name  # facing +x
        for x, y in c[:, :2]:
            cell = track.grid.world_to_cell(float(x), float(y))
            assert cell is not None and track.grid.is_free(*cell), (name, x, y)


def test_widths_are_narrow_and_no_gap_is_under_the_minimum(written):
    for name, track in written.items():
        width = track.centerline_array[:, 2] + track.centerline_array[:, 3]
        assert width.min() >= MIN_GAP - 0.05, name  # one pixel of rounding
        assert np.median(width) <= 1.6, name  # the issue: corridors of about 0.7-1.6 m
    hall = written["hallway-64"].centerline_array
    assert (hall[:, 2] + hall[:, 3]).min() < 0.85  # the boxes make it narrower than its narrowest side (1.2 m)


def test_a_box_that_leaves_too_little_is_refused():
    with pytest.raises(SupsafeError, match="under 0.7 m"):
        hallway_loop(19.0, (1.0, 0.8, 1.2, 0.9), (Box(1, 0.5, 0.5, 0.2),))
    with pytest.raises(SupsafeError, match="widths"):
        hallway_loop(19.0, (1.0, 0.6, 1.2, 0.9))
    with pytest.raises(SupsafeError, match="unknown narrow track"):
        make_narrow_track("nope")


def test_lengths_and_hairpin_radius():
    assert math.isclose(make_narrow_track("hallway-19").length, 19.0, rel_tol=0.02)
    assert math.isclose(make_narrow_track("hallway-64").length, 64.0, rel_tol=0.02)
    hairpin = hairpin_loop(0.9, 1.0, 4.0)
    assert 1 / 0.9 * 0.9 < hairpin.max_curvature < 1 / 0.9 * 1.3  # the U-turns are the tightest part
