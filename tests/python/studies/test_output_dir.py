"""supsafe.output_dir.prepare_output_dir: the one '--force clears known files' rule."""

import pytest

from supsafe.errors import SupsafeError
from supsafe.output_dir import prepare_output_dir

KNOWN = ("report.md", "runs", "eval*.json")


def test_a_missing_or_empty_folder_is_used_as_it_is(tmp_path):
    out = prepare_output_dir(tmp_path / "a" / "b", KNOWN, force=False, kind="study")
    assert out.is_dir()
    assert prepare_output_dir(out, KNOWN, force=False, kind="study") == out


def test_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(SupsafeError, match="exists and is not a directory"):
        prepare_output_dir(tmp_path / "f", KNOWN, force=True, kind="study")


def test_force_clears_only_known_entries_and_refuses_unknown_ones_untouched(tmp_path):
    (tmp_path / "report.md").write_text("old")
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "x.csv").write_text("1")
    (tmp_path / "eval-gbr.json").write_text("{}")
    with pytest.raises(SupsafeError, match=r"output directory exists \(use --force"):
        prepare_output_dir(tmp_path, KNOWN, force=False, kind="study")
    (tmp_path / "mine.txt").write_text("keep")
    with pytest.raises(SupsafeError, match="only replaces a previous study; it also holds mine.txt"):
        prepare_output_dir(tmp_path, KNOWN, force=True, kind="study")
    assert (tmp_path / "report.md").read_text() == "old"  # nothing deleted
    (tmp_path / "mine.txt").unlink()
    prepare_output_dir(tmp_path, KNOWN, force=True, kind="study")
    assert list(tmp_path.iterdir()) == []
