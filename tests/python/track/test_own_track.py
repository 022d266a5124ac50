"""Bring your own track, loading side: a plain x, y centerline, a folder holding the map, load-time
warnings, the checks of a centerline against its map before any kernel build, and the cache of
extracted centerlines (a read-only map folder works)."""

import shutil

import numpy as np
import pytest

from supsafe.errors import SupsafeError, SupsafeWarning
from supsafe.sim.env import F1TenthEnv
from supsafe.track.centerline_cache import ensure_centerline
from supsafe.track.centerline_checks import closure, outside_free, validate_track
from supsafe.track.generator import generate_track, write_track
from supsafe.track.maps import centerline_cache_path, load_centerline_csv, load_map, resolve_map
from supsafe.track.slamlike import slamlike_from_generated, write_slamlike

# SLAM-like maps have noise speckles: load_map's "isolated blobs" warning (tests/python/track/test_despeckle.py)
pytestmark = pytest.mark.filterwarnings("ignore:.*isolated blob:supsafe.errors.SupsafeWarning")


@pytest.fixture(scope="module")
def loop():
    return generate_track(20.0, 1.1, 3)


@pytest.fixture()
def loop_yaml(tmp_path, loop):
    return write_track(loop, tmp_path / "lab" / "lab")[0]


@pytest.fixture()
def slam_yaml(tmp_path, loop):
    slam = slamlike_from_generated(loop, seed=2, box_size=0.2, box_offset=0.3)
    return write_slamlike(slam, tmp_path / "slam" / "mylab")[0]


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(folder))
    return folder


def write_csv(path, rows):
    path.write_text("\n".join(",".join(f"{v:.4f}" for v in row) for row in rows) + "\n")


def one_line_error(info) -> str:
    msg = str(info.value)
    assert "\n" not in msg, msg
    return msg


# ---------------------------------------------------------------- a plain x, y centerline


def test_plain_xy_centerline_gets_its_widths_from_the_map(loop_yaml, loop):
    csv = loop_yaml.with_name("lab_centerline.csv")
    write_csv(csv, loop.centerline[:, :2])
    m = load_map(loop_yaml, require_centerline=True)
    assert m.centerline_array.shape == (len(loop.centerline), 4)
    error = np.abs(m.centerline_array[:, 2:] - loop.centerline[:, 2:])
    assert np.percentile(error, 95) <= 0.1 and error.max() <= 0.15
    assert m.centerline.half_widths.shape == (len(loop.centerline), 2)
    with pytest.raises(SupsafeError, match="x, y alone: its widths are measured from the map"):
        load_centerline_csv(csv)  # no map to measure them on


def test_mixed_column_counts_are_refused(loop_yaml):
    csv = loop_yaml.with_name("lab_centerline.csv")
    csv.write_text("0,0\n1,0,0.5,0.5\n1,1\n")
    with pytest.raises(SupsafeError, match="expected 4 columns .* or 2 .*got 4 after 2"):
        load_map(loop_yaml)


# ---------------------------------------------------------------- a folder as the map


def test_a_folder_with_one_yaml_is_the_map(slam_yaml):
    assert resolve_map(slam_yaml.parent) == slam_yaml  # the folder is "slam", the yaml "mylab.yaml"
    assert load_map(str(slam_yaml.parent)).yaml_path == slam_yaml


def test_a_folder_with_several_yamls_lists_them(slam_yaml):
    shutil.copy(slam_yaml, slam_yaml.with_name("other.yaml"))
    with pytest.raises(SupsafeError) as info:
        load_map(slam_yaml.parent)
    msg = one_line_error(info)
    assert "2 yaml files" in msg and "mylab.yaml" in msg and "other.yaml" in msg


def test_a_folder_without_a_yaml(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SupsafeError, match="no map yaml"):
        resolve_map(tmp_path / "empty")


# ---------------------------------------------------------------- load-time warnings


def test_a_misspelt_yaml_key_warns_once_at_load(loop_yaml):
    loop_yaml.write_text(loop_yaml.read_text() + "free_thres: 0.3\n")
    with pytest.warns(SupsafeWarning, match="unknown yaml key.s. free_thres: ignored") as record:
        m = load_map(loop_yaml)
    assert len(record) == 1 and "\n" not in str(record[0].message)
    assert m.warnings and "free_thres" in m.warnings[0]


def test_the_paper_thresholds_make_slam_grey_drivable(tmp_path, loop):
    # The paper tracks' free_thresh 0.2 with trinary mode: p(205) = 50/255 = 0.196 < 0.2, so grey is free.
    slam = slamlike_from_generated(loop, seed=2, box_size=0)
    yaml_path = write_slamlike(slam, tmp_path / "g", free_thresh=0.2)[0]
    with pytest.warns(SupsafeWarning, match=r"grey \(205, SLAM unknown\) pixels count as free.*use free_thresh 0.196"):
        m = load_map(yaml_path)
    assert m.free[::-1][slam.image == 205].all()
    # map_saver's own 0.196 keeps grey unknown: no warning (pytest runs with warnings as errors)
    assert not load_map(write_slamlike(slam, tmp_path / "ok")[0]).free[::-1][slam.image == 205].any()


def test_a_paper_track_has_no_grey_and_no_warning(shared_dir):
    assert load_map(shared_dir / "maps" / "aut" / "aut.yaml").warnings == ()


# ---------------------------------------------------------------- the centerline against its map


def test_a_centerline_in_another_frame_is_one_error_line(loop_yaml):
    # The map's origin gets a yaw of 0.5 rad; the centerline csv was not rotated with it.
    text = loop_yaml.read_text()
    loop_yaml.write_text(text.replace(", 0]", ", 0.5]").replace(", 0.0]", ", 0.5]"))
    assert load_map(loop_yaml).origin[2] == 0.5  # loading alone is fine
    with pytest.raises(SupsafeError) as info:
        load_map(loop_yaml, require_centerline=True)
    msg = one_line_error(info)
    assert "centerline points lie outside the map's free space" in msg and "yaw 0.5" in msg


def test_a_corridor_centerline_does_not_close(loop_yaml, loop):
    write_csv(loop_yaml.with_name("lab_centerline.csv"), loop.centerline[: len(loop.centerline) // 2])
    m = load_map(loop_yaml)
    closes, gap, _ = closure(m.grid, m.centerline_array)
    assert not closes and gap > 1.0
    with pytest.raises(SupsafeError) as info:
        validate_track(m)
    assert "the centerline does not close" in one_line_error(info)


def test_implausible_clearance(loop_yaml, loop):
    wide = loop.centerline.copy()
    wide[:, 2:] *= 3.0  # the csv says the corridor is three times wider than the map shows
    write_csv(loop_yaml.with_name("lab_centerline.csv"), wide)
    with pytest.raises(SupsafeError) as info:
        load_map(loop_yaml, require_centerline=True)
    assert "implausible clearance" in one_line_error(info)


def test_a_start_in_a_wall(loop_yaml, loop):
    moved = np.roll(loop.centerline, -5, axis=0)
    moved[0, :2] += 1.0 * np.array([0.0, 1.0])  # the first point alone, a metre off the line
    write_csv(loop_yaml.with_name("lab_centerline.csv"), moved)
    m = load_map(loop_yaml)
    assert outside_free(m.grid, m.centerline_array)[0]
    with pytest.raises(SupsafeError) as info:
        validate_track(m)
    assert "first point, the start" in one_line_error(info)


def test_shipped_and_paper_centerlines_pass(shared_dir):
    for name in ("lab17", shared_dir / "maps" / "gbr" / "gbr.yaml"):
        validate_track(load_map(name))


# ---------------------------------------------------------------- the cache of extracted centerlines


def test_missing_centerline_says_how_to_make_one(slam_yaml, cache):
    for make in (lambda: load_map(slam_yaml, require_centerline=True), lambda: F1TenthEnv(map=str(slam_yaml))):
        with pytest.raises(SupsafeError) as info:
            make()
        msg = one_line_error(info)
        assert "has no centerline" in msg and f"supsafe map centerline {slam_yaml}" in msg
        assert "--extract-centerline" in msg


def test_extracted_centerline_is_cached_by_content(tmp_path, slam_yaml, cache, loop):
    before = sorted(slam_yaml.parent.iterdir())
    path, made = ensure_centerline(slam_yaml)
    assert made and path.parent == cache and path.name.startswith("centerline-")
    assert sorted(slam_yaml.parent.iterdir()) == before  # nothing written beside the map
    m = load_map(slam_yaml, require_centerline=True)
    assert m.centerline_path == path == centerline_cache_path(m.grid)
    assert m.centerline.length == pytest.approx(loop.length, rel=0.03)
    assert ensure_centerline(slam_yaml) == (path, False)  # made once
    # a renamed copy in another folder is the same map: it finds the same centerline
    copy = tmp_path / "copy"
    copy.mkdir()
    for f in slam_yaml.parent.iterdir():
        shutil.copy(f, copy / f.name.replace("mylab", "renamed"))
    (copy / "renamed.yaml").write_text((copy / "renamed.yaml").read_text().replace("mylab.pgm", "renamed.pgm"))
    assert load_map(copy / "renamed.yaml", require_centerline=True).centerline_path == path
    # a csv beside the map wins over the cached one
    beside = slam_yaml.with_name("mylab_centerline.csv")
    shutil.copy(path, beside)
    assert load_map(slam_yaml).centerline_path == beside
    assert ensure_centerline(slam_yaml) == (beside, False)


def test_extraction_that_finds_no_loop_is_one_error_line(tmp_path, loop, cache):
    image = loop.image.copy()
    image[:, image.shape[1] // 2] = 0  # a wall across the track: two dead-end corridors
    slam = slamlike_from_generated(loop, seed=2, box_size=0)
    slam = type(slam)(**{**slam.__dict__, "image": np.where(image > 128, slam.image, np.minimum(slam.image, 0))})
    yaml_path = write_slamlike(slam, tmp_path / "cut" / "cut")[0]
    with pytest.raises(SupsafeError) as info:
        ensure_centerline(yaml_path)
    assert "no loop" in one_line_error(info)
    assert not cache.exists() or not any(cache.iterdir())
