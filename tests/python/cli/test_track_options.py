"""The CLI with a user's own map: --extract-centerline on every command that needs a centerline, a
folder as --map, load-time warnings as one line, and a centerline that does not suit its map refused
in one line before any kernel is built."""

import shutil

import pytest

from supsafe.cli.main import main
from supsafe.track.generator import generate_track, write_track
from supsafe.track.slamlike import slamlike_from_generated, write_slamlike

# the commands that need a centerline
NEEDS_CENTERLINE = [["train"], ["evaluate"], ["demo"], ["kernel", "build"], ["soak"]]


@pytest.fixture(scope="module")
def loop():
    return generate_track(20.0, 1.1, 3)


@pytest.fixture()
def slam_yaml(tmp_path, loop):
    slam = slamlike_from_generated(loop, seed=2, box_size=0.2, box_offset=0.3)
    return write_slamlike(slam, tmp_path / "site" / "mylab")[0]  # a folder holding one yaml of another name


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(folder))
    return folder


def run(capsys, *argv):
    """(exit status, stdout, stderr lines) of `supsafe ARGV`."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err.splitlines()


def without_speckle_warning(err):
    """``err`` less load_map's one warning about the SLAM-like map's noise speckles (said once at most)."""
    speckles = [line for line in err if "isolated blobs of ≤ 4 cells" in line]
    assert len(speckles) <= 1, err
    return [line for line in err if line not in speckles]


def cached_centerlines(cache):
    return sorted(cache.glob("centerline-*.csv")) if cache.is_dir() else []


@pytest.mark.parametrize("command", NEEDS_CENTERLINE, ids=" ".join)
def test_extract_centerline_is_offered_where_a_centerline_is_needed(capsys, command):
    assert main([*command, "--help"]) == 0
    assert "--extract-centerline" in capsys.readouterr().out


def test_missing_centerline_error_says_how_to_make_one(tmp_path, slam_yaml, cache, capsys):
    status, _, err = run(capsys, "train", "--map", slam_yaml, "--steps", "10", "--out", tmp_path / "run")
    err = without_speckle_warning(err)
    assert status == 2 and len(err) == 1
    assert "has no centerline" in err[0] and "supsafe map centerline" in err[0] and "--extract-centerline" in err[0]
    assert not (tmp_path / "run").exists() and not cache.exists()  # refused before any work


def test_train_extracts_into_the_cache(tmp_path, slam_yaml, cache, capsys):
    before = sorted(slam_yaml.parent.iterdir())
    # The map folder as --map; a kernel file that does not exist stops the command after the extraction.
    status, _, err = run(capsys, "train", "--map", slam_yaml.parent, "--extract-centerline", "--kernel",
                         tmp_path / "none.kernel", "--out", tmp_path / "run")
    assert status == 2
    assert err[0].startswith("supsafe: extracted the centerline of") and "none.kernel" in err[-1]
    assert len(cached_centerlines(cache)) == 1
    assert sorted(slam_yaml.parent.iterdir()) == before  # the map folder is left as it was
    # later commands find it without the option
    status, out, _ = run(capsys, "map", "info", slam_yaml)
    assert status == 0 and "centerline     none" not in out and "start pose" in out


@pytest.mark.parametrize("argv", [
    ["evaluate", "{tmp}/no-run", "--map", "{map}", "--extract-centerline"],
    ["soak", "--map", "{map}", "--extract-centerline", "--kernel", "{tmp}/none.kernel"],
    ["demo", "--map", "{map}", "--extract-centerline", "--kernel", "{tmp}/none.kernel", "-o", "{tmp}/demo"],
    ["kernel", "build", "{map}", "--extract-centerline", "-o", "{tmp}/exists.kernel"],
], ids=lambda a: " ".join(a[:2]))
def test_every_command_extracts_before_its_own_work(tmp_path, slam_yaml, cache, capsys, argv):
    (tmp_path / "exists.kernel").write_text("")  # kernel build refuses to replace it, after the extraction
    status, _, err = run(capsys, *(a.format(tmp=tmp_path, map=slam_yaml) for a in argv))
    err = without_speckle_warning(err)
    assert status == 2 and err[0].startswith("supsafe: extracted the centerline of"), err
    assert len(err) == 2 and err[1].startswith("supsafe: error:")
    assert len(cached_centerlines(cache)) == 1


def test_load_warnings_are_one_line_each_and_not_repeated(tmp_path, loop, capsys):
    yaml_path = write_track(loop, tmp_path / "typo" / "typo")[0]
    yaml_path.write_text(yaml_path.read_text() + "free_thres: 0.3\n")
    status, out, err = run(capsys, "map", "info", yaml_path)
    assert status == 0 and "start pose" in out
    assert err == [f"supsafe: warning: {yaml_path}: unknown yaml key(s) free_thres: ignored (map_server reads "
                   "image, resolution, origin, negate, occupied_thresh, free_thresh, mode)"]
    # map check reports it among its figures, not a second time on stderr
    status, out, err = run(capsys, "map", "check", yaml_path)
    assert status == 0 and "unknown yaml key(s) free_thres" in out and err == []


def test_a_folder_with_several_yamls_is_one_error_line(slam_yaml, capsys):
    shutil.copy(slam_yaml, slam_yaml.with_name("old.yaml"))
    status, _, err = run(capsys, "map", "info", slam_yaml.parent)
    assert status == 2 and len(err) == 1 and "mylab.yaml" in err[0] and "old.yaml" in err[0]


def test_a_centerline_in_another_frame_is_refused_before_the_kernel_build(tmp_path, loop, cache, capsys):
    yaml_path = write_track(loop, tmp_path / "frame" / "frame")[0]
    yaml_path.write_text(yaml_path.read_text().replace(", 0]", ", 0.5]").replace(", 0.0]", ", 0.5]"))
    for argv in (["train", "--map", yaml_path, "--steps", "10", "--out", tmp_path / "run"],
                 ["kernel", "build", yaml_path, "-o", tmp_path / "k.kernel"]):
        status, _, err = run(capsys, *argv)
        assert status == 2 and len(err) == 1 and "outside the map's free space" in err[0], err
    assert not (tmp_path / "run").exists() and not (tmp_path / "k.kernel").exists()
    assert not cache.exists() or not any(cache.glob("*.kernel"))  # nothing was built
