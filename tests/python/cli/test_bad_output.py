"""Bad output paths are refused before any work (issue 14, item 5): every output of every command that
writes one is checked first — its nearest existing ancestor must be a folder where a file can be
created (tried, not read off permission bits: the suite may run as root, so the cases are a path
under a regular file and paths on /proc). The error is one line in supsafe's words (no raw
``[Errno N]``), the exit status is non-zero, no work was done and nothing was written."""

import os
import re

import pytest

from supsafe import _core
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.output_dir import check_output_location
from supsafe.safety.kernel import kernel_params
from supsafe.track.maps import load_map


@pytest.fixture()
def place(tmp_path, monkeypatch):
    """A working folder holding a regular file 'report.md' and a lab17 paper kernel 'k.kernel'."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "report.md").write_text("a report\n")
    _core.ViabilityKernel.build(load_map("lab17").grid, kernel_params("paper")).save(str(tmp_path / "k.kernel"))
    (tmp_path / "actions.csv").write_text("steer,speed\n0.0,1.0\n0.1,1.0\n")
    return tmp_path


BAD_FILES = ["/proc/out.bin", "/proc/nowhere/out.bin", "report.md/out.bin", "report.md/sub/out.bin"]


def _commands(out):
    return {
        "kernel build": ["kernel", "build", "lab17", "--kernel-profile", "paper", "-o", out],
        "kernel export": ["kernel", "export", "k.kernel", "--map", "lab17", "-o", out],
        "sim replay": ["sim", "replay", "lab17", "--actions", "actions.csv", "--pose", "0", "0", "0", "-o", out],
        "sim replay scans": ["sim", "replay", "lab17", "--actions", "actions.csv", "--pose", "0", "0", "0",
                             "-o", "states.csv", "--scans-every", "1", "--scans-out", out],
        "map centerline": ["map", "centerline", "lab17", "-o", out],
        "map check": ["map", "check", "lab17", "-o", out],
        "demo": ["demo", "--out", out],
    }


def _assert_refused(capsys, argv, place, before):
    rc = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc != 0, argv
    assert err.startswith("supsafe: error: ") and "\n" not in err, err
    assert "Errno" not in err and "Traceback" not in err, err
    assert re.search(r"cannot (write there|create the output directory)", err), err
    assert "sweep" not in captured.out and "wrote" not in captured.out  # no work was done
    assert sorted(os.listdir(place)) == before  # nothing written


@pytest.mark.parametrize("out", BAD_FILES)
@pytest.mark.parametrize("command", list(_commands("X")))
def test_each_output_is_checked_before_any_work(place, capsys, command, out):
    before = sorted(os.listdir(place))
    _assert_refused(capsys, _commands(out)[command], place, before)


def test_the_issue_cases(place, capsys):
    before = sorted(os.listdir(place))
    _assert_refused(capsys, ["demo", "--out", "/proc/demo"], place, before)
    os.mkdir(place / "demo1")
    (place / "demo1" / "report.md").write_text("x")
    before = sorted(os.listdir(place))
    _assert_refused(capsys, ["kernel", "build", "lab17", "--kernel-profile", "paper", "-o",
                             "demo1/report.md/k.kernel"], place, before)
    assert sorted(os.listdir(place / "demo1")) == ["report.md"]


def test_good_outputs_still_work(place, capsys):
    assert main(["kernel", "export", "k.kernel", "--map", "lab17", "-o", "new/deeper/k.npz"]) == 0
    assert (place / "new" / "deeper" / "k.npz").is_file()
    assert not [n for n in os.listdir(place) if n.startswith(".supsafe-probe")]


def test_check_output_location(tmp_path):
    check_output_location(tmp_path / "a" / "b" / "c.txt")  # missing folders are fine: they can be made
    check_output_location(tmp_path)
    (tmp_path / "f").write_text("")
    with pytest.raises(SupsafeError, match="is a file, not a folder"):
        check_output_location(tmp_path / "f" / "g.txt")
    with pytest.raises(SupsafeError, match="cannot create files in /proc"):
        check_output_location("/proc/x.txt")
    assert os.listdir(tmp_path) == ["f"]
