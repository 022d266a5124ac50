"""`supsafe demo`: bad input, and the whole main job (kernel, supervised training with zero crashes,
test laps without the supervisor, report with figures) in a shortened run on the default map."""

import json

import pytest

from supsafe.cli.main import main


def _cli(capsys, *argv):
    rc = main(list(argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--steps", "0"], "--steps must be a positive integer"),
        (["--laps", "none"], "--laps must be an integer"),
        (["--map", "atlantis"], "unknown map 'atlantis'"),
        (["--kernel-profile", "magic"], "unknown kernel profile"),
    ],
)
def test_demo_bad_input_is_one_line(tmp_path, capsys, args, message):
    rc, _, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"), *args)
    assert rc != 0 and message in err and len(err.strip().splitlines()) == 1


def test_demo_refuses_a_directory_it_did_not_write(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "thesis.tex").write_text("precious")
    rc, _, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"))
    assert rc != 0 and "exists" in err
    rc, _, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"), "--force")
    assert rc != 0 and "only replaces a previous demo" in err
    assert (tmp_path / "d" / "thesis.tex").read_text() == "precious"


@pytest.mark.slow
def test_demo_end_to_end_short(tmp_path, capsys, monkeypatch):
    pytest.importorskip("supsafe.sim.env")
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    # the paper profile builds in a tenth of a second: the robust default is exercised in test_training
    fast = ("--kernel-profile", "paper")
    rc, out, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"), "--steps", "400", "--laps", "1", "--json", *fast)
    assert rc == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["training_crashes"] == 0 and result["steps"] == 400
    report = tmp_path / "d" / "report.md"
    assert result["report"] == str(report) and report.is_file()
    text = report.read_text()
    assert "**crashes: 0**" in text and "figures/trajectories.png" in text
    for name in ("training_rewards", "steering", "trajectories", "interventions", "kernel_along_track"):
        assert (tmp_path / "d" / "figures" / f"{name}.png").is_file()
    assert "- interventions on the track: " in text and "- at the track direction: " in text
    # a second run reuses the cached kernel and needs --force for the same directory
    rc, _, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"), "--steps", "50", "--laps", "1", *fast)
    assert rc != 0 and "exists" in err
    rc, _, err = _cli(capsys, "demo", "--out", str(tmp_path / "d"), "--steps", "50", "--laps", "1", "--force", *fast)
    assert rc == 0 and "reused from cache" in err
