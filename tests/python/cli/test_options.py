"""The command-line convention: --version, one-line usage errors, --force before replacing anything,
the hidden deprecated aliases, and --kernel FILE really used instead of the cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

import supsafe
from supsafe.cli.main import main
from supsafe.safety.kernel import read_kernel


def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _same_kernel(a, b) -> bool:
    ka, kb = read_kernel(a), read_kernel(b)
    return ka.params.to_dict() == kb.params.to_dict() and ka.stats["safe_states"] == kb.stats["safe_states"]


def _one_error_line(err: str) -> bool:
    return len(err.strip().splitlines()) == 1


def test_version(capsys):
    rc, out, _ = _cli(capsys, "--version")
    assert rc == 0 and out.strip() == f"supsafe {supsafe.__version__}"


def test_usage_errors_are_one_line(capsys):
    rc, _, err = _cli(capsys, "train")
    assert rc == 2 and _one_error_line(err) and "--out" in err and "usage" not in err
    rc, _, err = _cli(capsys, "kernel", "build", "lab17", "-o", "k", "--kernel-profile", "magic")
    assert rc == 2 and _one_error_line(err) and "unknown kernel profile 'magic'" in err


@pytest.fixture(scope="module")
def paper_kernel(tmp_path_factory):
    """The paper-profile kernel of lab17, built through the CLI (a fraction of a second)."""
    out = tmp_path_factory.mktemp("kernel") / "lab17-paper.kernel"
    assert main(["kernel", "build", "lab17", "-o", str(out), "--kernel-profile", "paper"]) == 0
    return out


def test_kernel_build_refuses_to_replace_without_force(tmp_path, capsys, paper_kernel):
    out = tmp_path / "k.kernel"
    out.write_bytes(b"mine")
    rc, _, err = _cli(capsys, "kernel", "build", "lab17", "-o", out, "--kernel-profile", "paper")
    assert rc == 2 and _one_error_line(err) and str(out) in err and "--force" in err
    assert "building" not in err and out.read_bytes() == b"mine"  # refused before any work
    rc, out_text, err = _cli(capsys, "kernel", "build", "lab17", "-o", out, "--kernel-profile", "paper", "--force")
    assert rc == 0 and _same_kernel(out, paper_kernel)
    assert "0.050000" not in out_text


def test_deprecated_aliases_still_work(tmp_path, capsys, paper_kernel):
    out = tmp_path / "k.kernel"
    rc, _, err = _cli(capsys, "kernel", "build", "lab17", "--output", out, "--profile", "paper")
    assert rc == 0 and _same_kernel(out, paper_kernel)
    assert "--profile is deprecated; use --kernel-profile" in err and "--output is deprecated; use --out" in err
    rc, help_text, _ = _cli(capsys, "kernel", "build", "--help")
    assert rc == 0 and "--profile " not in help_text and "--output" not in help_text


def test_export_show_and_replay_refuse_to_replace_without_force(tmp_path, capsys, paper_kernel):
    npz, png = tmp_path / "k.npz", tmp_path / "k.png"
    for path in (npz, png):
        path.write_text("mine")
    for argv in (["kernel", "export", paper_kernel, "-o", npz],
                 ["kernel", "show", paper_kernel, "--map", "lab17", "-o", png]):
        rc, _, err = _cli(capsys, *argv)
        assert rc == 2 and _one_error_line(err) and "--force" in err and str(argv[-1]) in err
        assert argv[-1].read_text() == "mine"
        assert _cli(capsys, *argv, "--force")[0] == 0 and argv[-1].read_bytes() != b"mine"
    acts = tmp_path / "a.csv"
    acts.write_text("0.0,1.0\n" * 5)
    states = tmp_path / "s.csv"
    states.write_text("mine")
    replay = ["sim", "replay", "lab17", "--actions", acts, "--pose", "0", "0", "0", "-o", states]
    rc, _, err = _cli(capsys, *replay)
    assert rc == 2 and "--force" in err and states.read_text() == "mine"
    assert _cli(capsys, *replay, "--force")[0] == 0 and np.loadtxt(states, delimiter=",", skiprows=1).shape == (5, 7)


def test_map_info_prints_sensible_precision(capsys):
    rc, out, _ = _cli(capsys, "map", "info", "lab17")
    assert rc == 0 and "cells at 0.05 m" in out and "origin         (-4.2, -1.25, 0)" in out


def test_train_and_evaluate_use_the_given_kernel_file(tmp_path, capsys, monkeypatch, paper_kernel):
    pytest.importorskip("supsafe.sim.env")
    cache = tmp_path / "cache"
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(cache))
    run = tmp_path / "run"
    base = ["train", "--map", "lab17", "--steps", "40", "--select-rounds", "0", "--out", run, "--no-progress"]
    rc, _, err = _cli(capsys, *base, "--kernel", paper_kernel, "--kernel-profile", "robust")
    assert rc == 2 and "a paper kernel, not robust" in err and not run.exists()
    rc, _, err = _cli(capsys, *base[:2], "lab65", *base[3:], "--kernel", paper_kernel)
    assert rc == 2 and _one_error_line(err) and "another map" in err
    rc, out, err = _cli(capsys, *base, "--kernel", paper_kernel, "--json")
    assert rc == 0, err
    assert json.loads(out.strip().splitlines()[-1])["training_crashes"] == 0
    assert json.loads((run / "config.json").read_text())["kernel_profile"] == "paper"
    assert not cache.exists() or not list(cache.rglob("*.kernel"))  # nothing built or cached
    rc, _, err = _cli(capsys, "evaluate", run, "--laps", "1", "--kernel", paper_kernel)
    assert rc == 2 and "--with-supervisor" in err
    rc, out, err = _cli(capsys, "evaluate", run, "--laps", "1", "--with-supervisor", "--kernel", paper_kernel, "--json")
    assert rc == 0, err
    assert json.loads(out.strip().splitlines()[-1])["crashes"] == 0
    assert not cache.exists() or not list(cache.rglob("*.kernel"))
    rc, out, _ = _cli(capsys, "evaluate", run, "--laps", "1")
    assert rc == 0 and "1 test lap on lab17" in out and ("1 crash" in out or "0 crashes" in out)


def test_bench_supervisor_uses_the_given_kernel_file(capsys, paper_kernel):
    rc, out, err = _cli(capsys, "bench", "supervisor", "--map", "lab17", "--kernel", paper_kernel, "--calls", "2000",
                        "--python-calls", "200", "--json")
    assert rc == 0, err
    assert json.loads(out.strip().splitlines()[-1])["profile"] == "paper"
