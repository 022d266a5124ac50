"""OccupancyGrid / Centerline bindings: EDT against scipy (what f1tenth_gym uses), frames, hash, views."""

import gc
import math
import pickle

import numpy as np
import pytest
from scipy import ndimage

from supsafe._core import Centerline, OccupancyGrid, squared_distance_transform
from supsafe.track.maps import load_map

TRACKS = ("aut", "esp", "gbr", "mco")


# ---------------------------------------------------------------- EDT


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (7, 1), (33, 47), (120, 80)])
@pytest.mark.parametrize("p_free", [0.5, 0.9, 0.995])
def test_edt_matches_scipy_on_random_grids(shape, p_free):
    rng = np.random.default_rng([shape[0], shape[1], int(p_free * 1000)])
    free = rng.random(shape) < p_free
    free.flat[rng.integers(free.size)] = False  # at least one occupied cell, as on any real map
    res = 0.05
    g = OccupancyGrid(free, res, (0.0, 0.0, 0.0))
    want = ndimage.distance_transform_edt(free) * res
    assert g.distance_field.shape == shape
    assert g.distance_field.dtype == np.float32
    assert np.abs(g.distance_field - want).max() <= 1e-5


def test_squared_transform_matches_scipy():
    rng = np.random.default_rng(5)
    feature = rng.random((64, 90)) < 0.01
    got = squared_distance_transform(feature)
    want = ndimage.distance_transform_edt(~feature) ** 2
    assert got.shape == feature.shape
    np.testing.assert_array_equal(got, want.astype(np.float32))
    assert np.isinf(squared_distance_transform(np.zeros((3, 4), bool))).all()


@pytest.mark.parametrize("track", TRACKS)
def test_edt_matches_scipy_on_real_track(shared_dir, track):
    m = load_map(shared_dir / "maps" / track / f"{track}.yaml", binarize="gym")
    # f1tenth_gym: flip the image, pixel > 128 free, resolution * scipy EDT.
    img = np.asarray(m.image)[::-1].astype(np.float64)
    free = img > 128
    want = ndimage.distance_transform_edt(free) * m.resolution
    diff = np.abs(m.grid.distance_field - want)
    assert diff.max() <= 1e-5, f"{track}: max |EDT - scipy| = {diff.max()}"


# ---------------------------------------------------------------- frames


def test_world_cell_round_trip_with_rotated_origin():
    rng = np.random.default_rng(0)
    origin = (-3.2, 7.5, 0.9)
    g = OccupancyGrid(np.ones((40, 60), np.uint8), 0.1, origin)
    c, s = math.cos(origin[2]), math.sin(origin[2])
    for _ in range(300):
        i, j = int(rng.integers(60)), int(rng.integers(40))
        x, y = g.cell_center(i, j)
        mx, my = (i + 0.5) * 0.1, (j + 0.5) * 0.1
        assert x == pytest.approx(origin[0] + c * mx - s * my, abs=1e-12)
        assert y == pytest.approx(origin[1] + s * mx + c * my, abs=1e-12)
        assert g.world_to_cell(x, y) == (i, j)
        # Anywhere inside the cell maps back to it (floor, not round).
        u, v = rng.uniform(0.01, 0.99, size=2) * 0.1
        wx, wy = g.map_to_world(i * 0.1 + u, j * 0.1 + v)
        assert g.world_to_cell(wx, wy) == (i, j)
        assert g.world_to_map(wx, wy) == pytest.approx((i * 0.1 + u, j * 0.1 + v), abs=1e-12)


def test_world_to_cell_rejects_off_grid_and_non_finite():
    g = OccupancyGrid(np.ones((3, 4), bool), 1.0, (10.0, 20.0, 0.0))
    assert g.world_to_cell(10.0, 20.0) == (0, 0)
    assert g.world_to_cell(13.99, 22.99) == (3, 2)
    for x, y in [(9.99, 20.5), (14.0, 20.5), (10.5, 23.0), (math.nan, 21.0), (math.inf, 21.0), (1e300, 21.0)]:
        assert g.world_to_cell(x, y) is None
    assert g.distance(0.0, 0.0) == 0.0
    assert not g.is_free(-1, 0) and not g.is_free(0, 3)


def test_rows_are_y_and_distance_reads_the_containing_cell():
    free = np.ones((5, 8), bool)
    free[0, 0] = False  # row 0 = y index 0 = at the origin
    g = OccupancyGrid(free, 0.5, (0.0, 0.0, 0.0))
    assert g.nx == 8 and g.ny == 5 and g.shape == (5, 8)
    assert not g.is_free(0, 0) and g.is_free(1, 0)
    assert g.distance(3.9, 0.1) == pytest.approx(0.5 * 7)  # cell (7, 0)
    assert g.distance(0.1, 2.4) == pytest.approx(0.5 * 4)  # cell (0, 4)
    assert g.distance(3.9, 0.1) == g.distance_field[0, 7]


# ---------------------------------------------------------------- hash, views, pickling


def test_hash_changes_with_any_field():
    rng = np.random.default_rng(1)
    free = rng.random((6, 7)) < 0.6
    base = OccupancyGrid(free, 0.05, (1.0, 2.0, 0.1)).hash
    assert OccupancyGrid(free.astype(np.uint8) * 7, 0.05, (1.0, 2.0, 0.1)).hash == base
    flipped = free.copy()
    flipped[3, 4] = ~flipped[3, 4]
    others = [
        OccupancyGrid(flipped, 0.05, (1.0, 2.0, 0.1)),
        OccupancyGrid(free.reshape(7, 6), 0.05, (1.0, 2.0, 0.1)),
        OccupancyGrid(free, 0.0500001, (1.0, 2.0, 0.1)),
        OccupancyGrid(free, 0.05, (1.0001, 2.0, 0.1)),
        OccupancyGrid(free, 0.05, (1.0, 2.0001, 0.1)),
        OccupancyGrid(free, 0.05, (1.0, 2.0, 0.1001)),
    ]
    hashes = [o.hash for o in others]
    assert base not in hashes
    assert len(set(hashes)) == len(hashes)


def test_views_are_read_only_zero_copy_and_keep_the_grid_alive():
    free = np.ones((30, 20), bool)
    free[10, 5] = False
    g = OccupancyGrid(free, 0.1)
    d1, d2 = g.distance_field, g.distance_field
    assert np.shares_memory(d1, d2)  # both views of the one C++ buffer, no copy
    assert not d1.flags.writeable
    with pytest.raises(ValueError):
        d1[0, 0] = 1.0
    cells = g.free_cells
    assert cells.dtype == np.uint8 and cells.shape == (30, 20)
    np.testing.assert_array_equal(cells, free)
    expected = d1.copy()
    del g
    gc.collect()
    np.testing.assert_array_equal(d1, expected)  # the view kept its owner alive
    assert cells[10, 5] == 0


def test_pickle_round_trip():
    rng = np.random.default_rng(2)
    g = OccupancyGrid(rng.random((12, 9)) < 0.7, 0.05, (1.0, -2.0, 0.3))
    h = pickle.loads(pickle.dumps(g))
    assert h.hash == g.hash and h.origin == g.origin and h.resolution == g.resolution
    np.testing.assert_array_equal(h.distance_field, g.distance_field)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"free": np.ones((3, 4), np.float64)}, "dtype bool or uint8"),
        ({"free": np.ones(12, bool)}, "2-D array"),
        ({"free": np.ones((0, 4), bool)}, "nx > 0 and ny > 0"),
        ({"resolution": 0.0}, "resolution must be finite and > 0"),
        ({"resolution": math.nan}, "resolution must be finite and > 0"),
        ({"origin": (0.0, 1.0)}, "origin must be a sequence of 3 numbers"),
        ({"origin": (0.0, math.inf, 0.0)}, "origin (x, y, yaw) must be finite"),
        ({"origin": "abc"}, "origin must be a sequence of 3 numbers"),
    ],
)
def test_grid_constructor_rejects_bad_input(kwargs, message):
    args = {"free": np.ones((3, 4), bool), "resolution": 0.05, "origin": (0.0, 0.0, 0.0)}
    args.update(kwargs)
    with pytest.raises(ValueError) as exc:
        OccupancyGrid(args["free"], args["resolution"], args["origin"])
    assert message in str(exc.value)
    assert str(exc.value).startswith("supsafe: ")


# ---------------------------------------------------------------- centerline


def _loop(n=80, seed=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 6.0 * (1 + 0.15 * np.sin(3 * t + 0.4)) + rng.uniform(-0.2, 0.2, n)
    return np.column_stack([r * np.cos(t), 0.6 * r * np.sin(t)])


def _brute_project(pts, p):
    a = pts
    b = np.roll(pts, -1, axis=0)
    d = b - a
    t = np.clip(((p - a) * d).sum(1) / (d * d).sum(1), 0, 1)
    foot = a + t[:, None] * d
    dist = np.hypot(*(p - foot).T)
    k = int(np.argmin(dist))
    seg_len = np.hypot(*d.T)
    s = np.concatenate([[0], np.cumsum(seg_len)])[k] + t[k] * seg_len[k]
    cross = d[k, 0] * (p[1] - foot[k, 1]) - d[k, 1] * (p[0] - foot[k, 0])
    return s % seg_len.sum(), dist[k], np.sign(cross), 0 < t[k] < 1


def test_centerline_projection_matches_brute_force():
    pts = _loop()
    c = Centerline(pts)
    rng = np.random.default_rng(4)
    queries = rng.uniform([-9, -6], [9, 6], size=(400, 2))
    for q in queries:
        s, lat, seg = c.project(*q)
        s_ref, dist_ref, sign_ref, interior = _brute_project(pts, q)
        assert abs(lat) == pytest.approx(dist_ref, abs=1e-9)
        gap = abs(s - s_ref)
        assert min(gap, c.length - gap) == pytest.approx(0.0, abs=1e-9)
        assert 0 <= s < c.length and 0 <= seg < len(pts)
        if interior and dist_ref > 1e-9:
            assert np.sign(lat) == sign_ref
    s_many, lat_many, seg_many = c.project_many(queries)
    ref = np.array([c.project(*q) for q in queries])
    np.testing.assert_array_equal(s_many, ref[:, 0])
    np.testing.assert_array_equal(lat_many, ref[:, 1])
    np.testing.assert_array_equal(seg_many, ref[:, 2].astype(int))


def test_centerline_lateral_is_positive_left_of_driving_direction():
    square = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)  # counter-clockwise
    c = Centerline(square)
    assert c.project(2.0, 0.5)[1] == pytest.approx(0.5)  # inside = left
    assert c.project(2.0, -0.5)[1] == pytest.approx(-0.5)
    assert Centerline(square[::-1]).project(2.0, 0.5)[1] == pytest.approx(-0.5)


def test_centerline_local_projection_wraps():
    pts = _loop(120)
    c = Centerline(pts)
    q = pts[118] * 1.03
    ref = c.project(*q)
    for hint in (1, 0, 119, -1, 240):
        assert c.project_local(*q, hint, 6) == ref


def test_centerline_lookups_and_views():
    square = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    widths = np.full((4, 2), 0.8)
    c = Centerline(square, widths)
    assert c.length == 16.0 and len(c) == 4 and c.size == 4
    np.testing.assert_array_equal(c.arc_lengths, [0, 4, 8, 12])
    np.testing.assert_array_equal(c.points, square)
    np.testing.assert_array_equal(c.half_widths, widths)
    assert not c.points.flags.writeable
    assert c.point_at(6.0) == pytest.approx((4.0, 2.0))
    assert c.point_at(-2.0) == pytest.approx((0.0, 2.0))
    assert c.heading_at(6.0) == pytest.approx(math.pi / 2)
    assert c.forward_distance(15.0, 1.0) == pytest.approx(2.0)
    assert Centerline(square).half_widths.shape == (0, 2)


@pytest.mark.parametrize(
    "points, widths, message",
    [
        (np.zeros((3, 3)), None, "shape (N, 2)"),
        (np.array([[0, 0], [1, 0]], float), None, "at least 3 points"),
        (np.array([[0, 0], [1, 0], [1, 0], [0, 1]], float), None, "zero length"),
        (np.array([[0, 0], [1, 0], [math.nan, 1]], float), None, "finite"),
        (np.array([[0, 0], [1, 0], [0, 1]], float), np.ones((2, 2)), "one per point"),
        (np.array([[0, 0], [1, 0], [0, 1]], float), -np.ones((3, 2)), ">= 0"),
        ("abc", None, "numeric array"),
    ],
)
def test_centerline_rejects_bad_input(points, widths, message):
    with pytest.raises(ValueError) as exc:
        Centerline(points, widths)
    assert message in str(exc.value)
