"""--max-speed / --speeds / --mu on train, evaluate and demo: shown in the help, checked before any work
(one error line, non-zero exit)."""

from __future__ import annotations

import pytest

from supsafe.cli.main import main


def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize("command", ["train", "evaluate", "demo"])
def test_speed_options_are_in_the_help(capsys, command):
    rc, out, _ = _cli(capsys, command, "--help")
    assert rc == 0
    for option in ("--max-speed", "--speeds", "--mu"):
        assert option in out


@pytest.mark.parametrize("argv, message", [
    (["--speeds", "4"], "--max-speed"),
    (["--mu", "0.5"], "--max-speed"),
    (["--max-speed", "0"], "--max-speed must be a positive number"),
    (["--max-speed", "fast"], "--max-speed must be a positive number"),
    (["--max-speed", "3", "--speeds", "1"], "--speeds must be >= 2"),
    (["--max-speed", "3", "--kernel-profile", "paper"], "robust"),
])
def test_bad_speed_options_are_one_line(capsys, tmp_path, argv, message):
    for command in (["train", "--out", tmp_path / "run", "--steps", "10"], ["demo", "--out", tmp_path / "demo"]):
        rc, _, err = _cli(capsys, *command, *argv)
        assert rc != 0
        assert message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "run").exists() and not (tmp_path / "demo").exists()
