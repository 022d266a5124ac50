"""Centerline extraction: the paper's tracks against their shipped centerlines, loop topology errors,
direction, start, widths."""

import numpy as np
import pytest
from PIL import Image

from supsafe._core import OccupancyGrid
from supsafe.errors import SupsafeError
from supsafe.track.centerline_extraction import (
    centerline_widths,
    drivable_cells,
    extract_centerline,
    write_centerline_csv,
)
from supsafe.track.generator import generate_track
from supsafe.track.maps import load_centerline_csv, load_map

TRACKS = ("aut", "esp", "gbr", "mco")


def distances_to_polyline(points, loop):
    closed = np.vstack([loop, loop[:1]])
    a, seg = closed[:-1], np.diff(closed, axis=0)
    len2 = (seg**2).sum(axis=1)
    out = np.empty(len(points))
    for k, p in enumerate(points):
        t = np.clip(((p - a) * seg).sum(axis=1) / len2, 0.0, 1.0)
        out[k] = np.hypot(*(a + t[:, None] * seg - p).T).min()
    return out


def signed_area(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def ring_grid(size=120, inner=20, outer=45, centre=(60, 60), res=0.05):
    """A circular corridor (annulus) as an OccupancyGrid; radii in cells."""
    r, c = np.mgrid[:size, :size]
    d = np.hypot(r - centre[0], c - centre[1])
    return OccupancyGrid((d > inner) & (d < outer), res, (0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def small_track():
    return generate_track(20.0, 1.1, 3)


def grid_of(track):
    return OccupancyGrid(np.ascontiguousarray(track.image[::-1] > 128), track.resolution, track.origin)


@pytest.mark.parametrize("track", TRACKS)
def test_paper_tracks_match_the_shipped_centerline(shared_dir, track):
    m = load_map(shared_dir / "maps" / track / f"{track}.yaml", require_centerline=True)
    ref = m.centerline_array
    cl = extract_centerline(m)  # from the image only
    d = np.concatenate([distances_to_polyline(cl[:, :2], ref[:, :2]), distances_to_polyline(ref[:, :2], cl[:, :2])])
    assert np.percentile(d, 95) <= 0.10 and d.max() <= 0.25
    spacing = np.hypot(*np.diff(cl[:, :2], axis=0).T)
    assert spacing == pytest.approx(0.1, abs=0.01)
    # widths against the shipped width at the nearest shipped point
    nearest = np.argmin(((cl[:, None, :2] - ref[None, :, :2]) ** 2).sum(axis=2), axis=1)
    err = np.abs(cl[:, 2:] - ref[nearest, 2:]).ravel()
    assert np.percentile(err, 95) <= 0.10
    # the paper's centerlines start at (0, 0), where the map's origin lies in the corridor
    assert np.hypot(*cl[0, :2]) < 0.15  # the nearest loop point (gbr: the lines run 0.1 m apart there)


def test_direction_counter_clockwise_by_default_and_clockwise_flips(small_track):
    g = grid_of(small_track)
    ccw = extract_centerline(g)
    cw = extract_centerline(g, clockwise=True)
    assert signed_area(ccw[:, :2]) > 0 > signed_area(cw[:, :2])
    # right and left swap with the direction
    assert np.median(cw[:, 2]) == pytest.approx(np.median(ccw[:, 3]), abs=0.02)


def test_generated_track_centerline_and_widths(small_track):
    cl = extract_centerline(grid_of(small_track))
    d = distances_to_polyline(cl[:, :2], small_track.centerline[:, :2])
    assert np.percentile(d, 95) < 0.05
    assert np.median(cl[:, 2:]) == pytest.approx(small_track.width / 2, abs=0.05)
    assert np.hypot(*cl[0, :2]) < 0.1  # starts where the generator starts: the world origin


def test_start_picks_the_first_point_and_must_be_in_the_corridor(small_track):
    g = grid_of(small_track)
    target = small_track.centerline[len(small_track.centerline) // 2, :2]
    cl = extract_centerline(g, start=target)
    assert np.hypot(*(cl[0, :2] - target)) < 0.06
    with pytest.raises(SupsafeError, match="from the loop: it must lie in the track's corridor"):
        extract_centerline(g, start=(100.0, 100.0))
    with pytest.raises(SupsafeError, match="start must be two finite numbers"):
        extract_centerline(g, start=(1.0,))


def test_spacing_is_honoured(small_track):
    cl = extract_centerline(grid_of(small_track), spacing=0.25)
    assert np.hypot(*np.diff(cl[:, :2], axis=0).T) == pytest.approx(0.25, abs=0.02)
    with pytest.raises(SupsafeError, match="spacing must be"):
        extract_centerline(grid_of(small_track), spacing=0)


def test_dead_end_corridor_is_no_loop():
    free = np.zeros((60, 120), bool)
    free[20:40, 10:110] = True  # a straight corridor closed at both ends
    free[20:50, 100:110] = True  # with a bend: still a dead end
    with pytest.raises(SupsafeError, match="no loop") as info:
        extract_centerline(OccupancyGrid(free, 0.05))
    assert "dead-end corridor" in str(info.value) and "\n" not in str(info.value)


def test_no_free_cells():
    with pytest.raises(SupsafeError, match="no drivable cells"):
        extract_centerline(OccupancyGrid(np.zeros((10, 10), bool), 0.05))


def test_several_loops_are_listed_and_start_picks_one():
    a = ring_grid(size=120, centre=(60, 60)).free_cells.astype(bool)
    b = ring_grid(size=120, inner=15, outer=35, centre=(60, 60)).free_cells.astype(bool)
    free = np.hstack([a, b])  # two separate circular tracks side by side
    g = OccupancyGrid(free, 0.05)
    with pytest.raises(SupsafeError, match=r"several loops found \(2\)") as info:
        extract_centerline(g)
    msg = str(info.value)
    assert "--start X Y" in msg and "m through (" in msg and "\n" not in msg
    # the right ring is centred at column 180 = x 9.025 m; its corridor's middle is 25 cells out
    cl = extract_centerline(g, start=(9.025 + 1.25, 3.025))
    assert cl[:, 0].min() > 6.0
    assert np.hypot(cl[:, 0] - 9.025, cl[:, 1] - 3.025) == pytest.approx(1.25, abs=0.06)


def test_box_in_the_corridor_is_passed_on_its_wider_side():
    g = ring_grid(size=160, inner=30, outer=70, centre=(80, 80))  # corridor 2 m wide, radius 1.5 .. 3.5 m
    free = g.free_cells.astype(bool).copy()
    free[76:85, 125:134] = False  # a 0.45 m box 2.25..2.7 m from the centre: the outer passage is wider
    cl = extract_centerline(OccupancyGrid(free, 0.05))
    centre = np.array([80.5, 80.5]) * 0.05
    radius = np.hypot(*(cl[:, :2] - centre).T)
    box = np.array([129.5, 80.5]) * 0.05
    beside_box = np.hypot(*(cl[:, :2] - box).T) < 0.8
    assert beside_box.any() and radius[beside_box].min() > 2.8  # went round the outside of the box
    far = np.hypot(*(cl[:, :2] - box).T) > 1.5
    assert np.abs(radius[far] - 2.5).max() < 0.1  # and keeps to the middle elsewhere


def test_speckles_are_removed_but_walls_are_not():
    g = ring_grid(size=120)
    free = g.free_cells.astype(bool).copy()
    free[60, 92] = free[61, 92] = False  # a 2-pixel speckle in the corridor
    free[30:33, 60:63] = False  # a 3x3 blob: holds a 0.15 m disc, stays
    drivable = drivable_cells(OccupancyGrid(free, 0.05))
    assert drivable[60, 92] and drivable[61, 92]
    assert not drivable[31, 61]
    np.testing.assert_array_equal(drivable[~free & ~np.isin(np.arange(120), [60, 61])[:, None]],
                                  free[~free & ~np.isin(np.arange(120), [60, 61])[:, None]])


def test_centerline_widths_of_a_plain_xy_line(small_track):
    g = grid_of(small_track)
    w = centerline_widths(g, small_track.centerline[:, :2])
    assert w.shape == (len(small_track.centerline), 2)
    np.testing.assert_allclose(w, small_track.width / 2, atol=0.06)
    with pytest.raises(SupsafeError, match="expected"):
        centerline_widths(g, np.zeros((2, 2)))


def test_write_centerline_csv_round_trip(tmp_path, small_track):
    cl = extract_centerline(grid_of(small_track))
    p = write_centerline_csv(tmp_path / "x_centerline.csv", cl, comment="made by a test")
    assert p.read_text().startswith("# made by a test\n")
    np.testing.assert_allclose(load_centerline_csv(p), cl, atol=1e-4)


def test_track_map_input(tmp_path, small_track):
    Image.fromarray(small_track.image).save(tmp_path / "t.png")
    (tmp_path / "t.yaml").write_text(
        f"image: t.png\nresolution: {small_track.resolution}\norigin: {list(small_track.origin)}\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    cl = extract_centerline(load_map(tmp_path / "t.yaml"))
    assert len(cl) == pytest.approx(small_track.length / 0.1, abs=3)
    with pytest.raises(SupsafeError, match="expected a TrackMap or an OccupancyGrid"):
        extract_centerline("t.yaml")
