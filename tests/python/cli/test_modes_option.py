"""--modes on train, evaluate and demo (issue 12 item 5): in the help, bad values one line before any work, refused
with --kernel FILE (which holds its own), and handed on to the kernel the command builds or loads (the paper profile
here: a kernel of lab17 in a fraction of a second; no speed-kernel builds)."""

from __future__ import annotations

import json

import pytest

from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.rl.train_config import TrainConfig
from supsafe.safety.kernel import read_kernel


class _Stop(SupsafeError):
    """Raised by a stand-in to end a command (as an error) once it has shown what it would build."""


def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _one_line(err: str) -> bool:
    return len(err.strip().splitlines()) == 1


def _cached_modes(cache) -> list:
    return sorted(int(read_kernel(p).params.modes) for p in cache.rglob("*.kernel"))


@pytest.mark.parametrize("command", ["train", "evaluate", "demo"])
def test_modes_is_in_the_help(capsys, command):
    rc, out, _ = _cli(capsys, command, "--help")
    assert rc == 0 and "--modes N" in out and "steering levels" in out


@pytest.mark.parametrize("value, message", [
    ("0", "--modes must be a positive integer"),
    ("many", "--modes must be an integer"),
    ("100", "modes must be in [1, 64]"),
])
def test_bad_modes_are_one_line_before_any_work(capsys, tmp_path, value, message):
    for command in (["train", "--out", tmp_path / "run", "--steps", "10"], ["demo", "--out", tmp_path / "demo"]):
        rc, _, err = _cli(capsys, *command, "--modes", value)
        assert rc != 0 and message in err and _one_line(err), (command, err)
    assert not (tmp_path / "run").exists() and not (tmp_path / "demo").exists()
    if value != "100":  # evaluate checks the number before it looks for the run
        rc, _, err = _cli(capsys, "evaluate", tmp_path / "no-run", "--with-supervisor", "--modes", value)
        assert rc != 0 and message in err and _one_line(err)


def test_modes_is_refused_with_a_kernel_file_and_on_evaluate_without_the_supervisor(capsys, tmp_path):
    kernel = tmp_path / "k.kernel"  # never read: the refusal comes first
    for argv in (["train", "--out", tmp_path / "run"], ["demo", "--out", tmp_path / "demo"],
                 ["evaluate", tmp_path / "run", "--with-supervisor"]):
        rc, _, err = _cli(capsys, *argv, "--kernel", kernel, "--modes", "5")
        assert rc != 0 and "holds its own" in err and _one_line(err), (argv, err)
    rc, _, err = _cli(capsys, "evaluate", tmp_path / "run", "--modes", "5")
    assert rc != 0 and "--with-supervisor" in err and _one_line(err)
    assert not (tmp_path / "run").exists() and not (tmp_path / "demo").exists()


def test_train_config_modes_make_the_supervisors_kernel():
    assert TrainConfig().supervisor_kernel_params() is None  # the robust kernel chosen for the map, as before
    params = TrainConfig(kernel_modes=5).validate().supervisor_kernel_params()
    assert (params.to_dict()["profile"], params.modes, params.speeds) == ("robust", 5, 1)
    params = TrainConfig(kernel_profile="paper", kernel_modes=7).validate().supervisor_kernel_params()
    assert (params.to_dict()["profile"], params.modes) == ("paper", 7)
    params = TrainConfig(max_speed=2.0, kernel_modes=3).validate().supervisor_kernel_params()
    assert (params.modes, params.speeds, params.speed) == (3, 4, 2.0)


def test_train_and_evaluate_build_the_kernel_of_the_given_modes(capsys, tmp_path, monkeypatch):
    pytest.importorskip("supsafe.sim.env")
    cache = tmp_path / "cache"
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(cache))
    run = tmp_path / "run"
    rc, out, err = _cli(capsys, "train", "--map", "lab17", "--kernel-profile", "paper", "--modes", "5", "--steps", "40",
                        "--select-rounds", "0", "--out", run, "--no-progress", "--json")
    assert rc == 0, err
    assert json.loads((run / "config.json").read_text())["kernel_modes"] == 5
    assert _cached_modes(cache) == [5]
    rc, _, err = _cli(capsys, "train", "--out", run, "--resume", "--modes", "7")
    assert rc != 0 and "kernel_modes=5" in err and _one_line(err)
    rc, out, err = _cli(capsys, "evaluate", run, "--laps", "1", "--with-supervisor", "--json")
    assert rc == 0, err
    assert _cached_modes(cache) == [5]  # the run's kernel, found in the cache
    rc, out, err = _cli(capsys, "evaluate", run, "--laps", "1", "--with-supervisor", "--modes", "3", "--json")
    assert rc == 0, err
    assert _cached_modes(cache) == [3, 5]


@pytest.mark.parametrize("extra, expected", [
    ([], (None, None, None)),  # no params: the robust kernel chosen for the map, as before
    (["--modes", "5"], ("robust", 5, 1)),
    (["--kernel-profile", "paper", "--modes", "7"], ("paper", 7, 1)),
    (["--max-speed", "2", "--modes", "3"], ("robust", 3, 4)),
])
def test_demo_builds_the_kernel_of_the_given_modes(capsys, tmp_path, monkeypatch, extra, expected):
    from supsafe.safety import kernel_cache

    seen = []

    def fake_get_kernel(track_map, params=None, **kwargs):
        seen.append(params)
        raise _Stop

    monkeypatch.setattr(kernel_cache, "get_kernel", fake_get_kernel)
    rc, _, _ = _cli(capsys, "demo", "--out", tmp_path / "demo", *extra)
    assert rc != 0 and len(seen) == 1
    params = seen[0]
    got = (None, None, None) if params is None else (params.to_dict()["profile"], params.modes, params.speeds)
    assert got == expected
