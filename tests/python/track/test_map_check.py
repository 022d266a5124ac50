"""check_map / write_check_png and the CLI's `supsafe map centerline` and `supsafe map check`:
figures, warnings, and one clear error line with nothing written for unsuitable maps."""

import json
import math

import numpy as np
import pytest
from PIL import Image

from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.track.check import check_map, check_png_coordinates, write_check_png
from supsafe.track.generator import generate_track
from supsafe.track.maps import load_centerline_csv, load_map
from supsafe.track.slamlike import slamlike_from_generated, write_slamlike

# SLAM-like maps have noise speckles: load_map's "isolated blobs" warning (tests/python/track/test_despeckle.py)
pytestmark = pytest.mark.filterwarnings("ignore:.*isolated blob:supsafe.errors.SupsafeWarning")


@pytest.fixture(scope="module")
def narrow_loop():
    return generate_track(20.0, 1.1, 3)


@pytest.fixture()
def slam_yaml(tmp_path, narrow_loop):
    return write_slamlike(slamlike_from_generated(narrow_loop, seed=2, box_size=0.2, box_offset=0.3),
                          tmp_path / "lab")[0]


def write_plain(tmp_path, name, image, extra="", free_thresh=0.196, centerline=None):
    Image.fromarray(image).save(tmp_path / f"{name}.png")
    y = tmp_path / f"{name}.yaml"
    y.write_text(f"image: {name}.png\nresolution: 0.05\norigin: [-4.0, -1.0, 0.0]\noccupied_thresh: 0.65\n"
                 f"free_thresh: {free_thresh}\n{extra}")
    if centerline is not None:
        (tmp_path / f"{name}_centerline.csv").write_text(centerline)
    return y


def test_check_paper_track_uses_its_csv(shared_dir):
    r = check_map(shared_dir / "maps" / "gbr" / "gbr.yaml")
    assert r.centerline_source == "file" and r.closes and r.warnings == []
    assert r.length == pytest.approx(202.73, abs=0.01)
    assert 1.4 < r.narrowest[0] < 1.8 and 0.3 < r.tightest[0] < 3.0
    assert r.unknown_fraction == 0.0 and r.border_free_cells == 0


def test_check_slamlike_map_extracts_and_draws(tmp_path, slam_yaml, narrow_loop):
    r = check_map(slam_yaml)
    assert r.centerline_source == "extracted" and r.closes
    assert r.length == pytest.approx(narrow_loop.length, rel=0.03)
    assert r.unknown_fraction > 0.3 and [w for w in r.warnings if 'isolated blob' not in w] == []
    assert any('isolated blobs of ≤ 4 cells in the free space' in w for w in r.warnings)  # the speckles
    assert r.narrowest[0] < narrow_loop.width  # the box narrows the corridor
    d = json.loads(json.dumps(r.to_dict()))
    assert d["centerline_source"] == "extracted" and d["closes"] is True
    png = write_check_png(r, tmp_path / "check.png")
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 600


def test_check_png_is_drawn_in_the_coordinates_the_report_prints():
    pts = np.array([[2.55, -0.23], [-1.5, -2.0]])
    # no yaw: world coordinates, whatever the origin (the text report's narrowest/tightest read the same)
    np.testing.assert_allclose(check_png_coordinates(pts, (-1.5, -2.0, 0.0)), pts)
    # a yaw: the image's axes through the origin; the origin stays put, a point along world +y at
    # yaw pi/2 lies along the image's +x
    np.testing.assert_allclose(check_png_coordinates([[-1.5, -1.0]], (-1.5, -2.0, math.pi / 2)), [[-0.5, -2.0]],
                               atol=1e-12)


def test_unknown_yaml_key_warning(tmp_path, narrow_loop):
    r = check_map(write_plain(tmp_path, "typo", narrow_loop.image, extra="free_thres: 0.3\n"))
    assert any("unknown yaml key(s) free_thres" in w for w in r.warnings)


def test_grey_drivable_warning(tmp_path, narrow_loop):
    image = narrow_loop.image.copy()
    image[image > 128] = 205  # a SLAM map whose free space was saved grey, read with free_thresh 0.25
    r = check_map(write_plain(tmp_path, "g", image, free_thresh=0.25))
    assert any("grey (205, SLAM unknown) pixels count as free" in w for w in r.warnings)


def test_centerline_in_another_frame_and_not_closing(tmp_path, narrow_loop):
    cl = narrow_loop.centerline
    rotated = cl.copy()
    c, s = np.cos(0.5), np.sin(0.5)
    rotated[:, :2] = cl[:, :2] @ np.array([[c, s], [-s, c]]) + [1.5, 0.0]
    text = "\n".join(",".join(f"{v:.4f}" for v in row) for row in rotated) + "\n"
    r = check_map(write_plain(tmp_path, "frame", narrow_loop.image, centerline=text))
    assert any("outside the free space: is the csv in the map's frame" in w for w in r.warnings)
    half = cl[: len(cl) // 2]  # a corridor, not a loop
    text = "\n".join(",".join(f"{v:.4f}" for v in row) for row in half) + "\n"
    r = check_map(write_plain(tmp_path, "half", narrow_loop.image, centerline=text))
    assert not r.closes and any("does not close" in w for w in r.warnings)


def test_border_warning(tmp_path, narrow_loop):
    rows = np.nonzero((narrow_loop.image > 128).any(axis=1))[0]
    r = check_map(write_plain(tmp_path, "cut", narrow_loop.image[rows[0] + 3:]))
    assert r.border_free_cells > 0 and any("touches the image border" in w for w in r.warnings)


def blocked_ring(gap: float) -> np.ndarray:
    """A 0.8 m corridor round an 8 x 4 m block (5 cm cells), a box in the bottom corridor leaving
    ``gap`` m: the image of a loop that a car fits through only where ``gap`` >= its width."""
    res, w = 0.05, 0.8
    ny, nx = 100, 180  # 5 x 9 m
    yy, xx = (np.mgrid[0:ny, 0:nx] + 0.5) * res
    yy = yy[::-1]  # row 0 is the top
    free = (xx > 0.5) & (xx < 8.5) & (yy > 0.5) & (yy < 4.5) & ~((xx > 0.5 + w) & (xx < 8.5 - w) & (yy > 0.5 + w)
                                                                    & (yy < 4.5 - w))
    free &= ~((xx > 4.0) & (xx < 4.3) & (yy < 0.5 + w - gap))
    return np.where(free, 254, 0).astype(np.uint8)


@pytest.mark.parametrize("gap, warned", [(0.25, True), (0.45, False)])
def test_a_passage_narrower_than_the_car_is_a_warning(tmp_path, gap, warned):
    r = check_map(write_plain(tmp_path, "ring", blocked_ring(gap)))
    assert r.narrowest[0] == pytest.approx(gap, abs=0.06)
    said = [w for w in r.warnings if "narrower than the car (0.31 m wide)" in w]
    assert bool(said) == warned, r.warnings
    if warned:
        assert f"{r.narrowest[0]:.2f} m at (" in said[0]


# ---------------------------------------------------------------- CLI


def test_cli_centerline_writes_beside_the_map(slam_yaml, capsys, narrow_loop):
    assert main(["map", "centerline", str(slam_yaml)]) == 0
    out = slam_yaml.with_name("lab_centerline.csv")
    assert "wrote" in capsys.readouterr().out
    arr = load_centerline_csv(out)
    assert arr.shape[1] == 4
    m = load_map(slam_yaml, require_centerline=True)  # now it loads with one
    assert m.centerline.length == pytest.approx(narrow_loop.length, rel=0.03)
    # a second run refuses to replace it
    assert main(["map", "centerline", str(slam_yaml)]) == 2
    err = capsys.readouterr().err
    assert "exists; use --force" in err and err.count("\n") == 1
    assert main(["map", "centerline", str(slam_yaml), "--force", "--clockwise", "-o", str(out)]) == 0


def test_cli_centerline_start_and_output(tmp_path, slam_yaml, narrow_loop):
    target = narrow_loop.centerline[40, :2]
    out = tmp_path / "mine.csv"
    assert main(["map", "centerline", str(slam_yaml), "--start", str(target[0]), str(target[1]), "-o", str(out)]) == 0
    assert np.hypot(*(load_centerline_csv(out)[0, :2] - target)) < 0.1


def test_cli_check_json_and_png(tmp_path, slam_yaml, capsys):
    png = tmp_path / "c.png"
    assert main(["map", "check", str(slam_yaml), "--json", "-o", str(png)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["closes"] and d["centerline_source"] == "extracted" and png.is_file()
    assert main(["map", "check", str(slam_yaml), "-o", str(png)]) == 2  # exists
    assert main(["map", "check", str(slam_yaml)]) == 0
    assert "narrowest" in capsys.readouterr().out


def dead_end(tmp_path):
    image = np.zeros((60, 120), np.uint8)
    image[20:40, 10:110] = 255
    return write_plain(tmp_path, "corridor", image)


@pytest.mark.parametrize("case", ["dead end", "malformed yaml", "missing image", "empty", "no map"])
def test_cli_unsuitable_maps_one_error_line_nothing_written(tmp_path, capsys, case):
    if case == "dead end":
        y, match = dead_end(tmp_path), "no loop"
    elif case == "malformed yaml":
        y, match = tmp_path / "bad.yaml", "malformed yaml"
        y.write_text("image: m.png\nresolution: [0.05\n")
    elif case == "missing image":
        y, match = tmp_path / "gone.yaml", "not found"
        y.write_text("image: gone.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    elif case == "empty":
        y, match = write_plain(tmp_path, "black", np.zeros((20, 20), np.uint8)), "no drivable cells"
    else:
        y, match = tmp_path / "nothing.yaml", "not found"
    before = set(tmp_path.iterdir())
    for argv in (["map", "centerline", str(y)], ["map", "check", str(y), "-o", str(tmp_path / "x.png")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert set(tmp_path.iterdir()) == before


def test_cli_several_loops_say_start_picks_one(tmp_path, capsys):
    r, c = np.mgrid[:120, :240]
    d1, d2 = np.hypot(r - 60, c - 60), np.hypot(r - 60, c - 180)
    image = np.where(((d1 > 20) & (d1 < 45)) | ((d2 > 20) & (d2 < 45)), 255, 0).astype(np.uint8)
    y = write_plain(tmp_path, "two", image)
    assert main(["map", "centerline", str(y)]) == 2
    err = capsys.readouterr().err
    assert "several loops found (2)" in err and "--start X Y" in err and err.count("\n") == 1
    assert not (tmp_path / "two_centerline.csv").exists()


def test_load_map_says_how_to_make_a_centerline(slam_yaml):
    with pytest.raises(SupsafeError, match="supsafe map centerline"):
        load_map(slam_yaml, require_centerline=True)


def test_cli_check_coverage_reports_the_default_kernel(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["map", "check", "lab17", "--coverage", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kernel"]["covered"] and d["kernel"]["chosen"] == "9 modes at 2.0 m/s" and d["kernel"]["coverage"] >= 0.9
    assert d["car_turning_radius_m"] == pytest.approx(0.80, abs=0.01)
    assert main(["map", "check", "lab17", "--coverage"]) == 0  # the cached choice: no build
    out = capsys.readouterr().out
    assert "kernel         9 modes at 2.0 m/s, covers 100 % of the centerline" in out
    assert "the car turns no tighter than 0.80 m" in out


def test_cli_check_coverage_exits_1_and_says_why_when_nothing_covers(tmp_path, capsys, monkeypatch):
    # The choice itself is tested in safety/test_kernel_choice.py; here: what map check makes of its failure.
    from supsafe.safety import kernel_cache
    from supsafe.safety.kernel_choice import KernelChoiceError

    def nothing_covers(track, **_):
        raise KernelChoiceError(f"no robust kernel of map '{track.name}' covers 90 % of the centerline (...)", ())

    monkeypatch.setattr(kernel_cache, "get_kernel", nothing_covers)
    assert main(["map", "check", "lab17", "--coverage"]) == 1
    assert "kernel         none: no robust kernel of map 'lab17' covers 90 %" in capsys.readouterr().out
