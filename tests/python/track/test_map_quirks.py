"""Real map quirks, end to end through load_map and the centerline extraction: pgm P2 / P5 and png,
negate, trinary / scale / raw modes, an origin yaw, grey unknown space, speckles, free space on the
image border. SLAM-like maps (track.slamlike) stand in for real lab maps."""

import math

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from supsafe.track.centerline_extraction import extract_centerline
from supsafe.track.generator import generate_track
from supsafe.track.maps import load_map
from supsafe.track.slamlike import FREE, UNKNOWN, slamlike_from_generated, slamlike_from_map, write_slamlike

# SLAM-like maps have noise speckles: load_map's "isolated blobs" warning (tests/python/track/test_despeckle.py)
pytestmark = pytest.mark.filterwarnings("ignore:.*isolated blob:supsafe.errors.SupsafeWarning")

CLEARANCE = 0.15  # [m] the extracted centerline keeps at least this far from every wall cell


def wall_clearance(track_map, slam, cl):
    """Smallest distance [m] from the centerline (densified) to a wall cell (speckles are not walls)."""
    walls = ((slam.image != FREE) & ~slam.speckles)[::-1]
    dist = ndimage.distance_transform_edt(~walls) * track_map.resolution
    closed = np.vstack([cl[:, :2], cl[:1, :2]])
    dense = np.vstack([closed[i] + t * (closed[i + 1] - closed[i]) for i in range(len(cl)) for t in (0, 0.5)])
    cells = [track_map.grid.world_to_cell(x, y) for x, y in dense]
    assert all(c is not None for c in cells)
    return min(float(dist[j, i]) for i, j in cells)


def assert_good_loop(track_map, slam, cl, length=None):
    assert len(cl) > 20
    gap = np.hypot(*(cl[0, :2] - cl[-1, :2]))
    assert gap < 0.15  # closed: the last point is one step from the first
    assert wall_clearance(track_map, slam, cl) >= CLEARANCE
    if length is not None:
        assert np.hypot(*np.diff(np.vstack([cl[:, :2], cl[:1, :2]]), axis=0).T).sum() == pytest.approx(length, rel=0.03)


@pytest.fixture(scope="module")
def narrow_loop():
    return generate_track(20.0, 1.1, 3)


@pytest.mark.parametrize("track", ["aut", "esp", "gbr", "mco"])
def test_slamlike_paper_tracks_give_a_closed_centerline_clear_of_the_walls(shared_dir, tmp_path, track):
    paper = load_map(shared_dir / "maps" / track / f"{track}.yaml", require_centerline=True)
    slam = slamlike_from_map(paper, seed=7)
    assert slam.box_center is not None and slam.speckles.any()
    yaml_path, image_path = write_slamlike(slam, tmp_path / f"{track}_slam")
    assert image_path.read_bytes()[:2] == b"P5" and not (tmp_path / f"{track}_slam_centerline.csv").exists()
    m = load_map(yaml_path)
    assert m.centerline is None
    assert_good_loop(m, slam, extract_centerline(m), length=paper.centerline.length)


@pytest.mark.parametrize("image_format, magic", [("P5", b"P5"), ("P2", b"P2"), ("png", b"\x89P")])
def test_image_formats(tmp_path, narrow_loop, image_format, magic):
    slam = slamlike_from_generated(narrow_loop, seed=2, box_size=0.2, box_offset=0.3)
    yaml_path, image_path = write_slamlike(slam, tmp_path / "lab", image_format=image_format)
    assert image_path.read_bytes()[:2] == magic
    m = load_map(yaml_path)
    np.testing.assert_array_equal(m.image, slam.image)
    assert_good_loop(m, slam, extract_centerline(m), length=narrow_loop.length)


def test_grey_unknown_is_not_drivable(tmp_path, narrow_loop):
    slam = slamlike_from_generated(narrow_loop, seed=2)
    m = load_map(write_slamlike(slam, tmp_path / "lab")[0])
    grey = np.asarray(m.image)[::-1] == UNKNOWN
    assert grey.mean() > 0.3 and not m.free[grey].any()


def test_speckles_do_not_bend_the_centerline(tmp_path, narrow_loop):
    clean = slamlike_from_generated(narrow_loop, seed=2, speckles=0, box_size=0)
    noisy = slamlike_from_generated(narrow_loop, seed=2, speckles=80, box_size=0)
    assert noisy.speckles.sum() > 80
    a = extract_centerline(load_map(write_slamlike(clean, tmp_path / "clean")[0]))
    b = extract_centerline(load_map(write_slamlike(noisy, tmp_path / "noisy")[0]))
    d = np.min(np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1]), axis=1)
    assert d.max() < 0.03


def write_plain(tmp_path, name, image, extra="", origin=(-1.0, -1.5, 0.0), free_thresh=0.196):
    Image.fromarray(image).save(tmp_path / f"{name}.png")
    y = tmp_path / f"{name}.yaml"
    y.write_text(f"image: {name}.png\nresolution: 0.05\norigin: {list(origin)}\noccupied_thresh: 0.65\n"
                 f"free_thresh: {free_thresh}\n{extra}")
    return y


def test_negate(tmp_path, narrow_loop):
    plain = load_map(write_plain(tmp_path, "plain", narrow_loop.image, origin=narrow_loop.origin))
    negated = load_map(write_plain(tmp_path, "neg", 255 - narrow_loop.image, "negate: 1\n", origin=narrow_loop.origin))
    np.testing.assert_array_equal(plain.free, negated.free)
    np.testing.assert_allclose(extract_centerline(negated), extract_centerline(plain))


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
def test_modes(tmp_path, narrow_loop, mode):
    image = narrow_loop.image.copy()
    if mode == "raw":  # raw: the pixel is the occupancy in percent; 255 is unknown
        image = np.where(narrow_loop.image > 128, 0, 100).astype(np.uint8)
    m = load_map(write_plain(tmp_path, mode, image, f"mode: {mode}\n", origin=narrow_loop.origin))
    np.testing.assert_array_equal(m.free, narrow_loop.image[::-1] > 128)
    cl = extract_centerline(m)
    assert np.hypot(*np.diff(np.vstack([cl[:, :2], cl[:1, :2]]), axis=0).T).sum() == pytest.approx(
        narrow_loop.length, rel=0.02)


def test_origin_yaw_rotates_the_centerline(tmp_path, narrow_loop):
    yaw = 0.5
    flat = extract_centerline(load_map(write_plain(tmp_path, "flat", narrow_loop.image, origin=(0.0, 0.0, 0.0))))
    turned_map = load_map(write_plain(tmp_path, "turned", narrow_loop.image, origin=(0.0, 0.0, yaw)))
    turned = extract_centerline(turned_map)
    c, s = math.cos(yaw), math.sin(yaw)
    expected = flat[:, :2] @ np.array([[c, s], [-s, c]])  # rotate about the origin by yaw
    d = np.min(np.hypot(turned[:, None, 0] - expected[None, :, 0], turned[:, None, 1] - expected[None, :, 1]), axis=1)
    assert d.max() < 0.02
    np.testing.assert_allclose(np.sort(turned[:, 2]), np.sort(flat[:, 2]), atol=0.03)
    # every point lies in the rotated map's free space
    assert all(turned_map.grid.is_free(*turned_map.grid.world_to_cell(x, y)) for x, y in turned[:, :2])


def test_free_space_touching_the_image_border(tmp_path, narrow_loop):
    free = narrow_loop.image > 128
    rows = np.nonzero(free.any(axis=1))[0]
    cropped = narrow_loop.image[rows[0] + 3:]  # cut through the top of the corridor
    assert (cropped[0] > 128).any()
    m = load_map(write_plain(tmp_path, "cut", cropped, origin=narrow_loop.origin))
    cl = extract_centerline(m)  # the image edge acts as a wall
    top = (m.grid.ny - 0.5) * m.resolution + m.origin[1]
    assert cl[:, 1].max() < top - 0.1
    assert min(m.grid.distance(x, y) for x, y in cl[:, :2]) > 0.1
