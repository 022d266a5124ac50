"""Track generator and `supsafe map generate`: geometry, determinism, files, bad input."""

import math

import numpy as np
import pytest
from scipy import ndimage

from supsafe._core import Centerline, OccupancyGrid
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.track.generator import generate_track, min_track_length, write_track
from supsafe.track.maps import load_map

CASES = [(65.0, 1.7, 1), (17.0, 1.5, 1), (30.0, 1.2, 5), (40.0, 2.0, 3), (12.0, 1.0, 2), (100.0, 1.8, 11)]
CAR_CURVATURE = math.tan(0.4) / 0.33  # what a 0.4 rad / 0.33 m wheelbase car can follow


def _grid(track):
    return OccupancyGrid(np.ascontiguousarray(track.image[::-1] > 128), track.resolution, track.origin)


def _segments_intersect(p):
    """True if any two non-adjacent segments of the closed polyline p cross (orientation test)."""
    a, b = p, np.roll(p, -1, axis=0)
    n = len(p)

    def orient(p0, p1, q):
        return np.sign((p1[..., 0] - p0[..., 0]) * (q[..., 1] - p0[..., 1])
                       - (p1[..., 1] - p0[..., 1]) * (q[..., 0] - p0[..., 0]))

    A, B = a[:, None], b[:, None]
    C, D = a[None, :], b[None, :]
    cross = (orient(A, B, C) * orient(A, B, D) < 0) & (orient(C, D, A) * orient(C, D, B) < 0)
    i, j = np.indices((n, n))
    gap = np.minimum(np.abs(i - j), n - np.abs(i - j))
    return bool((cross & (gap > 1)).any())


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"L{c[0]:g}-W{c[1]:g}-s{c[2]}")
def case(request):
    length, width, seed = request.param
    return length, width, seed, generate_track(length, width, seed)


def test_length_within_five_percent(case):
    length, _, _, tr = case
    c = Centerline(tr.centerline[:, :2])
    assert abs(c.length - length) <= 0.05 * length
    assert tr.length == pytest.approx(c.length)


def test_closed_loop_evenly_resampled(case):
    _, _, _, tr = case
    p = tr.centerline[:, :2]
    seg = np.hypot(*(np.roll(p, -1, axis=0) - p).T)  # includes the closing segment
    assert seg.max() < 0.12 and seg.min() > 0.08  # ~0.1 m everywhere, closing gap too
    assert not _segments_intersect(p)


def test_curvature_below_what_the_car_can_follow(case):
    _, _, _, tr = case
    p = tr.centerline[:, :2]
    # Menger curvature of consecutive triples.
    a, b, c = np.roll(p, 1, axis=0), p, np.roll(p, -1, axis=0)
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    k = 2 * cross / (np.hypot(*(b - a).T) * np.hypot(*(c - b).T) * np.hypot(*(c - a).T))
    assert np.abs(k).max() <= 0.55 * CAR_CURVATURE
    assert tr.max_curvature <= tr.curvature_limit * 1.02


def test_corridor_width_from_distance_field(case):
    _, width, _, tr = case
    g = _grid(tr)
    res = tr.resolution
    clear = np.array([g.distance(x, y) for x, y in tr.centerline[:, :2]])
    assert clear.min() >= width / 2 - res  # inside free space with W/2 - 1 px clearance
    assert clear.max() <= width / 2 + 1.5 * res  # and not wider than asked
    assert np.median(clear) == pytest.approx(width / 2, abs=res)
    np.testing.assert_allclose(tr.centerline[:, 2:], width / 2)


def test_walls_border_and_topology(case):
    _, width, _, tr = case
    free = tr.image > 128
    assert not (free[0].any() or free[-1].any() or free[:, 0].any() or free[:, -1].any())
    # One corridor forming a ring: one free region, two occupied ones (inside island, outside).
    assert ndimage.label(free)[1] == 1
    assert ndimage.label(~free, structure=np.ones((3, 3)))[1] == 2
    # Parts of the loop far apart along it are separated by a wall of at least min_wall (0.25 m).
    p = tr.centerline[:, :2]
    n = len(p)
    i, j = np.indices((n, n))
    gap = np.minimum(np.abs(i - j), n - np.abs(i - j)) * (tr.length / n)
    d = np.hypot(*(p[:, None] - p[None, :]).transpose(2, 0, 1))
    far = gap > math.pi / 2 * (width + 0.25)
    assert d[far].min() - width >= 0.25 - 1e-9
    assert tr.min_wall >= 0.25


def test_starts_straight_at_origin_counter_clockwise(case):
    _, _, _, tr = case
    p = tr.centerline[:, :2]
    np.testing.assert_array_equal(p[0], [0.0, 0.0])
    c = Centerline(p)
    assert c.heading_at(0.0) == pytest.approx(0.0, abs=1e-9)
    # Straight-ish start: the heading turns less over [-1 m, 1 m] round the start than it does
    # round most other points of the loop.
    def turn(s):
        return abs(np.angle(np.exp(1j * (c.heading_at(s + 1.0) - c.heading_at(s - 1.0)))))

    turns = np.array([turn(s) for s in np.linspace(0.0, c.length, 200, endpoint=False)])
    assert turn(0.0) <= np.quantile(turns, 0.3) + 1e-3
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert area > 0  # counter-clockwise: the island is on the left


def test_clockwise_option_reverses_direction():
    tr = generate_track(20.0, 1.5, 4, clockwise=True)
    p = tr.centerline[:, :2]
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert area < 0
    assert Centerline(p).heading_at(0.0) == pytest.approx(0.0, abs=1e-9)


def test_deterministic_for_a_seed():
    a = generate_track(30.0, 1.5, 7)
    b = generate_track(30.0, 1.5, 7)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.centerline, b.centerline)
    assert a.origin == b.origin
    c = generate_track(30.0, 1.5, 8)
    assert a.image.shape != c.image.shape or not np.array_equal(a.image, c.image)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"length": 5.0}, "too short"),
        ({"length": -3.0}, "length must be finite and > 0"),
        ({"length": math.nan}, "length must be finite and > 0"),
        ({"width": 0.0}, "width must be finite and > 0"),
        ({"width": 0.1}, "under 4 pixels"),
        ({"width": 4.0}, "corridors would overlap"),
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"seed": 1.5}, "seed must be an integer >= 0"),
        ({"resolution": 0.0}, "resolution must be finite and > 0"),
        ({"length": 20000.0, "resolution": 0.01}, "coarser resolution"),
        ({"length": "long"}, "length must be a number"),
    ],
)
def test_generator_rejects_bad_parameters(kwargs, message):
    args = {"length": 20.0, "width": 1.5, "seed": 0, "resolution": 0.05}
    args.update(kwargs)
    with pytest.raises(SupsafeError) as exc:
        generate_track(**args)
    assert message in str(exc.value)


def test_shortest_length_works():
    l_min = min_track_length(1.5)
    tr = generate_track(l_min * 1.001, 1.5, 0)
    assert tr.max_curvature <= tr.curvature_limit * 1.02


# ---------------------------------------------------------------- files and CLI


def test_write_track_round_trips_through_load_map(tmp_path):
    tr = generate_track(25.0, 1.4, 3)
    paths = write_track(tr, tmp_path / "out" / "loop", command="test")
    assert [p.name for p in paths] == ["loop.yaml", "loop.png", "loop_centerline.csv"]
    m = load_map(paths[0], require_centerline=True)
    np.testing.assert_array_equal(m.image, tr.image)
    np.testing.assert_allclose(m.centerline_array, tr.centerline, atol=1e-6)
    assert m.origin == pytest.approx(tr.origin)
    assert m.resolution == tr.resolution
    np.testing.assert_array_equal(m.free, load_map(paths[0], binarize="gym").free)
    assert "# Generated by: test" in paths[0].read_text()


def test_write_track_refuses_to_overwrite(tmp_path):
    tr = generate_track(20.0, 1.5, 1)
    write_track(tr, tmp_path / "t")
    before = (tmp_path / "t.png").read_bytes()
    other = generate_track(20.0, 1.5, 2)
    with pytest.raises(SupsafeError, match="refusing to overwrite"):
        write_track(other, tmp_path / "t")
    assert (tmp_path / "t.png").read_bytes() == before  # nothing lost
    write_track(other, tmp_path / "t", force=True)
    assert (tmp_path / "t.png").read_bytes() != before


def test_cli_generate(tmp_path, capsys):
    out = tmp_path / "maps" / "gen"
    argv = ["map", "generate", "--length", "18", "--width", "1.5", "--seed", "2", "-o", str(out)]
    assert main(argv) == 0
    assert "18.00 m loop" in capsys.readouterr().out
    m = load_map(tmp_path / "maps" / "gen.yaml", require_centerline=True)
    assert m.centerline.length == pytest.approx(18.0, rel=0.05)
    assert "supsafe map generate --length 18 --width 1.5 --seed 2" in (tmp_path / "maps" / "gen.yaml").read_text()
    # Second run refuses, one line on stderr, exit status 2; --force overwrites.
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "refusing to overwrite" in err and err.count("\n") == 1
    assert main(argv + ["--force"]) == 0


def test_cli_generate_bad_input_is_one_line(tmp_path, capsys):
    rc = main(["map", "generate", "--length", "3", "--width", "1.5", "--seed", "0", "-o", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("supsafe: error:") and "too short" in err
    assert not list(tmp_path.iterdir())


def test_cli_list_and_info(capsys):
    assert main(["map", "list"]) == 0
    out = capsys.readouterr().out
    assert "lab65 (default)" in out and "lab17" in out
    assert main(["map", "info", "lab17"]) == 0
    out = capsys.readouterr().out
    assert "centerline     170 points, 17.00 m" in out
