"""Map loading: map_server semantics, f1tenth_gym binarisation, centerlines, shipped maps, bad input."""

import contextlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from supsafe.errors import SupsafeError
from supsafe.track.maps import (
    DEFAULT_MAP,
    binarize_image,
    load_centerline_csv,
    load_map,
    resolve_map,
    shipped_maps,
)

TRACKS = ("aut", "esp", "gbr", "mco")
# Closed centerline lengths from ../shared/maps/SOURCES.md.
TRACK_LENGTHS = {"aut": 94.99, "esp": 237.46, "gbr": 202.73, "mco": 178.94}

YAML = """image: {image}
resolution: {resolution}
origin: {origin}
negate: {negate}
occupied_thresh: {occ}
free_thresh: {free}
"""


def write_map(
    tmp_path: Path,
    pixels=None,
    *,
    name="m",
    image=None,
    resolution="0.05",
    origin="[-1.0, -2.0, 0.0]",
    negate=0,
    occ=0.65,
    free=0.196,
    extra="",
    centerline=None,
    fmt="png",
) -> Path:
    """Write NAME.yaml (+ image, + centerline csv) into tmp_path and return the yaml path."""
    if pixels is None:
        pixels = np.full((20, 30), 255, np.uint8)
        pixels[[0, -1], :] = 0
        pixels[:, [0, -1]] = 0
    image = image or f"{name}.{fmt}"
    if pixels is not False:
        Image.fromarray(np.asarray(pixels)).save(tmp_path / image)
    y = tmp_path / f"{name}.yaml"
    y.write_text(
        YAML.format(image=image, resolution=resolution, origin=origin, negate=negate, occ=occ, free=free) + extra
    )
    if centerline is not None:
        (tmp_path / f"{name}_centerline.csv").write_text(centerline)
    return y


SQUARE_CSV = "0.2,0.2,0.1,0.1\n1.0,0.2,0.1,0.1\n1.0,0.6,0.1,0.1\n0.2,0.6,0.1,0.1\n"


@contextlib.contextmanager
def expect_error(match: str, *parts: str):
    """Expect a SupsafeError whose message contains `match` and every one of `parts`."""
    with pytest.raises(SupsafeError) as info:
        yield info
    msg = str(info.value)
    for p in (match, *parts):
        assert p in msg, msg


# ---------------------------------------------------------------- the real tracks


@pytest.mark.parametrize("track", TRACKS)
def test_real_track_loads_with_centerline(shared_dir, track):
    y = shared_dir / "maps" / track / f"{track}.yaml"
    m = load_map(y, require_centerline=True)
    assert m.name == track and m.yaml_path == y
    assert m.resolution == 0.05
    assert m.image.dtype == np.uint8 and m.image.shape == (m.grid.ny, m.grid.nx)
    assert m.centerline_array.shape[1] == 4
    assert m.centerline.length == pytest.approx(TRACK_LENGTHS[track], abs=0.01)
    # Every centerline point lies in free space with clearance (the track is ~1.8 m wide).
    clear = np.array([m.grid.distance(x, y) for x, y in m.centerline_array[:, :2]])
    assert clear.min() > 0.6
    assert m.start_pose[:2] == (0.0, 0.0)


@pytest.mark.parametrize("track", TRACKS)
def test_gym_and_yaml_binarisation_agree_on_real_tracks(shared_dir, track):
    y = shared_dir / "maps" / track / f"{track}.yaml"
    ros = load_map(y)
    gym = load_map(y, binarize="gym")
    # The images hold only 0 and 255, so the two rules must give the same grid.
    assert set(np.unique(ros.image)) <= {0, 255}
    np.testing.assert_array_equal(ros.free, gym.free)
    assert ros.grid.hash == gym.grid.hash
    # f1tenth_gym's own rule on the flipped image.
    np.testing.assert_array_equal(gym.free, np.asarray(gym.image)[::-1] > 128)


def test_gym_and_yaml_differ_on_grey_pixels(tmp_path):
    px = np.array([[0, 100, 129, 150, 200, 210, 255]], np.uint8)
    y = write_map(tmp_path, px, occ=0.65, free=0.196)
    # p = (255 - v) / 255: free below 0.196 means v > 205.02.
    np.testing.assert_array_equal(load_map(y).free[0], [False, False, False, False, False, True, True])
    np.testing.assert_array_equal(load_map(y, binarize="gym").free[0], px[0] > 128)


def test_image_is_flipped_so_row_zero_is_the_bottom(tmp_path):
    px = np.zeros((4, 5), np.uint8)
    px[-1, 2] = 255  # bottom image row
    m = load_map(write_map(tmp_path, px, origin="[10.0, 20.0, 0.0]", resolution="1.0"))
    assert m.grid.is_free(2, 0) and m.free.sum() == 1
    np.testing.assert_array_equal(m.image, px)  # the image as stored
    assert m.grid.world_to_cell(12.5, 20.5) == (2, 0)
    assert m.grid.distance(12.5, 20.5) == pytest.approx(1.0)


# ---------------------------------------------------------------- map_server modes


def test_trinary_unknown_is_not_drivable(tmp_path):
    px = np.array([[255, 230, 128, 60, 0]], np.uint8)  # p = 0, .098, .498, .765, 1
    free = load_map(write_map(tmp_path, px, occ=0.65, free=0.2)).free[0]
    np.testing.assert_array_equal(free, [True, True, False, False, False])


def test_negate_inverts_the_probability(tmp_path):
    px = np.array([[255, 230, 128, 20, 0]], np.uint8)  # negated p = v / 255
    free = load_map(write_map(tmp_path, px, negate=1, occ=0.65, free=0.2)).free[0]
    np.testing.assert_array_equal(free, [False, False, False, True, True])


def test_scale_mode_treats_transparent_pixels_as_unknown(tmp_path):
    rgba = np.zeros((1, 3, 4), np.uint8)
    rgba[0, :, :3] = 255
    rgba[0, :, 3] = [255, 128, 0]
    y = write_map(tmp_path, rgba, extra="mode: scale\n")
    np.testing.assert_array_equal(load_map(y).free[0], [True, False, False])
    y2 = write_map(tmp_path, rgba, name="t", extra="mode: trinary\n")
    np.testing.assert_array_equal(load_map(y2).free[0], [True, True, True])  # trinary ignores alpha


def test_raw_mode_reads_percent_occupancy(tmp_path):
    px = np.array([[0, 10, 50, 100, 255]], np.uint8)
    free = load_map(write_map(tmp_path, px, free=0.2, extra="mode: raw\n")).free[0]
    np.testing.assert_array_equal(free, [True, True, False, False, False])


def test_rgb_image_is_converted_to_luminance(tmp_path):
    rgb = np.zeros((1, 3, 3), np.uint8)
    rgb[0, 0] = [255, 255, 255]
    rgb[0, 1] = [255, 0, 0]  # luminance 76: occupied
    rgb[0, 2] = [0, 0, 0]
    m = load_map(write_map(tmp_path, rgb))
    assert m.image.ndim == 2 and m.image[0, 0] == 255 and m.image[0, 1] == 76
    np.testing.assert_array_equal(m.free[0], [True, False, False])


def test_pgm_image_loads(tmp_path):
    px = np.full((6, 7), 254, np.uint8)
    px[:, 0] = 0
    m = load_map(write_map(tmp_path, px, fmt="pgm"))
    assert m.free.sum() == 6 * 6 and not m.grid.is_free(0, 3)


def test_binarize_image_rejects_unknown_rule():
    with pytest.raises(SupsafeError, match="binarize must be one of"):
        binarize_image(np.zeros((2, 2), np.uint8), rule="otsu")


def test_all_occupied_map_loads(tmp_path):
    m = load_map(write_map(tmp_path, np.zeros((5, 6), np.uint8)))
    assert m.free.sum() == 0
    assert float(np.max(m.grid.distance_field)) == 0.0


def test_image_path_is_relative_to_the_yaml(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    y = write_map(tmp_path / "sub")
    monkeypatch.chdir(tmp_path)
    assert load_map(Path("sub") / y.name).grid.nx == 30


# ---------------------------------------------------------------- centerline files


def test_default_centerline_beside_the_yaml(tmp_path):
    m = load_map(write_map(tmp_path, centerline=SQUARE_CSV))
    assert m.centerline is not None and m.centerline.length == pytest.approx(2 * 0.8 + 2 * 0.4)
    np.testing.assert_array_equal(m.centerline_array[:, 2:], 0.1)
    assert m.centerline.half_widths.shape == (4, 2)


def test_no_centerline_is_fine_unless_required(tmp_path):
    y = write_map(tmp_path)
    m = load_map(y)
    assert m.centerline is None and m.centerline_array is None
    with expect_error("has no centerline", "m_centerline.csv"):
        load_map(y, require_centerline=True)
    with expect_error("has no centerline"):
        _ = m.start_pose


def test_explicit_centerline_path(tmp_path):
    y = write_map(tmp_path)
    other = tmp_path / "other.csv"
    other.write_text(SQUARE_CSV)
    assert load_map(y, centerline=other).centerline.size == 4


def test_explicit_centerline_path_must_exist(tmp_path):
    with expect_error("centerline csv not found", "nope.csv"):
        load_map(write_map(tmp_path), centerline=tmp_path / "nope.csv")


def test_centerline_csv_comments_header_and_closing_point(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("# a comment\nx_m, y_m, w_tr_right_m, w_tr_left_m\n" + SQUARE_CSV + "0.2,0.2,0.1,0.1  # closed\n\n")
    arr = load_centerline_csv(p)
    assert arr.shape == (4, 4)


@pytest.mark.parametrize(
    "text, message",
    [
        ("0,0,1,1\n1,0,1,1\nfoo,1,1,1\n", "not numbers"),
        ("0,0,1,1\n1,0,1\n2,1,1,1\n", "expected 4 columns"),
        ("0,0,1,1\n1,0,1,1,5\n2,1,1,1\n", "expected 4 columns"),
        ("0,0,1,1\n1,nan,1,1\n2,1,1,1\n", "non-finite"),
        ("0,0,1,1\n1,0,-1,1\n2,1,1,1\n", "negative half-width"),
        ("0,0,1,1\n1,0,1,1\n", "at least 3 points"),
        ("", "at least 3 points"),
        ("0,0,1,1\n1,0,1,1\n1,0,1,1\n2,1,1,1\n", "zero length"),
        ("x,y,wr,wl\nx,y,wr,wl\n0,0,1,1\n", "not numbers"),
    ],
)
def test_malformed_centerline_csv(tmp_path, text, message):
    y = write_map(tmp_path, centerline=text)
    with expect_error(message, "m_centerline.csv"):
        load_map(y)


def test_unreadable_centerline_csv(tmp_path):
    y = write_map(tmp_path, centerline="")
    (tmp_path / "m_centerline.csv").write_bytes(b"\xff\xfe\x00garbage\xff")
    with expect_error("cannot read centerline csv", "m_centerline.csv"):
        load_map(y)


# ---------------------------------------------------------------- bad yaml / image


def test_missing_yaml(tmp_path):
    with expect_error("map yaml not found", "absent.yaml"):
        load_map(tmp_path / "absent.yaml")


def test_malformed_yaml_syntax(tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text("image: m.png\nresolution: [0.05\n")
    with expect_error("malformed yaml", "bad.yaml"):
        load_map(y)


def test_yaml_that_is_not_a_mapping(tmp_path):
    y = tmp_path / "list.yaml"
    y.write_text("- 1\n- 2\n")
    with expect_error("expected a mapping", "list.yaml"):
        load_map(y)


@pytest.mark.parametrize("key", ["image", "resolution", "origin"])
def test_missing_required_key(tmp_path, key):
    y = write_map(tmp_path)
    y.write_text("\n".join(line for line in y.read_text().splitlines() if not line.startswith(key)))
    with expect_error("missing required key", key, "m.yaml"):
        load_map(y)


def test_missing_image(tmp_path):
    y = write_map(tmp_path, False, image="gone.png")
    with expect_error("not found", "gone.png", "m.yaml"):
        load_map(y)


def test_unreadable_image(tmp_path):
    y = write_map(tmp_path, False, image="junk.png")
    (tmp_path / "junk.png").write_bytes(b"this is not a png")
    with expect_error("cannot read map image", "junk.png", "m.yaml"):
        load_map(y)


def test_unsupported_image_mode(tmp_path):
    y = write_map(tmp_path, False, image="deep.png")
    Image.fromarray(np.full((3, 3), 40000, np.uint16)).save(tmp_path / "deep.png")
    with expect_error("unsupported mode", "deep.png"):
        load_map(y)


@pytest.mark.parametrize("value", ["0", "-0.05", ".nan", ".inf", "abc", "true"])
def test_bad_resolution(tmp_path, value):
    with expect_error("resolution must", "m.yaml"):
        load_map(write_map(tmp_path, resolution=value))


@pytest.mark.parametrize("value", ["[0, 0]", "[0, 0, 0, 0]", "[0, .nan, 0]", "[0, .inf, 0]", "[a, 0, 0]", "5",
                                   "[0, true, 0]"])
def test_bad_origin(tmp_path, value):
    with expect_error("origin must be 3 finite numbers", "m.yaml"):
        load_map(write_map(tmp_path, origin=value))


@pytest.mark.parametrize("key, occ, free", [("occupied_thresh", 1.5, 0.2), ("occupied_thresh", -0.1, 0.2),
                                            ("free_thresh", 0.65, -0.2), ("free_thresh", 0.65, 1.01)])
def test_threshold_out_of_range(tmp_path, key, occ, free):
    with expect_error(f"{key} must be in [0, 1]", "m.yaml"):
        load_map(write_map(tmp_path, occ=occ, free=free))


def test_free_threshold_above_occupied(tmp_path):
    with expect_error("must not exceed occupied_thresh", "m.yaml"):
        load_map(write_map(tmp_path, occ=0.3, free=0.6))


def test_non_numeric_threshold(tmp_path):
    with expect_error("free_thresh must be a number", "m.yaml"):
        load_map(write_map(tmp_path, free="low"))


def test_bad_negate(tmp_path):
    with expect_error("negate must be 0 or 1", "m.yaml"):
        load_map(write_map(tmp_path, negate=2))


def test_bad_mode(tmp_path):
    with expect_error("mode must be one of", "m.yaml"):
        load_map(write_map(tmp_path, extra="mode: fancy\n"))


def test_bad_binarize_option(tmp_path):
    with expect_error("binarize must be one of"):
        load_map(write_map(tmp_path), binarize="otsu")


# ---------------------------------------------------------------- shipped maps


def test_shipped_maps_are_found():
    maps = shipped_maps()
    assert {"lab65", "lab17"} <= set(maps)
    assert DEFAULT_MAP in maps
    for name, path in maps.items():
        assert path.name == f"{name}.yaml" and path.is_file()


@pytest.mark.parametrize("name, length, width", [("lab65", 65.0, 1.7), ("lab17", 17.0, 1.5)])
def test_shipped_maps_load_with_centerlines(name, length, width):
    m = load_map(name, require_centerline=True)
    assert m.name == name
    assert m.centerline.length == pytest.approx(length, rel=0.05)
    clear = np.array([m.grid.distance(x, y) for x, y in m.centerline_array[:, :2]])
    assert clear.min() >= width / 2 - m.resolution
    assert clear.max() <= width / 2 + 1.5 * m.resolution
    np.testing.assert_array_equal(load_map(name, binarize="gym").free, m.free)
    assert m.start_pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_resolve_map_by_name_path_and_directory(tmp_path):
    assert resolve_map("lab17") == shipped_maps()["lab17"]
    y = write_map(tmp_path, name=tmp_path.name)
    assert resolve_map(y) == y
    assert resolve_map(str(tmp_path)) == y


def test_resolve_map_unknown_name_lists_shipped_maps():
    with expect_error("unknown map 'nosuchmap'", "lab65", "lab17"):
        resolve_map("nosuchmap")


def test_resolve_map_missing_path(tmp_path):
    with expect_error("map file not found", "lab65"):
        resolve_map(tmp_path / "missing.yaml")
