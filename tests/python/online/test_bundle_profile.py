"""A driver bundle names the kernel profile its recording was made with, and the Python twin of the
C++ kernel_driver refuses --check with a kernel of another profile (issue 14, item 5)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import supsafe
from supsafe import _core
from supsafe.online.recording import bundle_kernel_profile, export_driver_bundle, kernel_profile_of
from supsafe.safety.kernel import kernel_params
from supsafe.track.maps import load_map

REPO = Path(__file__).resolve().parents[3]
LAB17 = REPO / "examples" / "data" / "lab17"
DRIVER = REPO / "examples" / "python" / "kernel_driver.py"


def _drive(*args: str) -> subprocess.CompletedProcess:
    paths = [str(Path(supsafe.__file__).parents[1]), str(Path(_core.__file__).parents[1])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    return subprocess.run([sys.executable, str(DRIVER), str(LAB17 / "lab17.yaml"), str(LAB17 / "recording.csv"),
                           "--rate", "0", *args], capture_output=True, text=True, env=env, timeout=120)


def test_shipped_bundle_names_the_paper_profile():
    assert bundle_kernel_profile(LAB17 / "lab17.yaml") == "paper"


def test_export_writes_the_profile_and_an_older_bundle_names_none(tmp_path):
    track = load_map(LAB17 / "lab17.yaml")
    paths = export_driver_bundle(track, tmp_path / "b", kernel_profile="robust")
    assert json.loads(paths["grid"].read_text())["kernel_profile"] == "robust"
    assert bundle_kernel_profile(paths["yaml"]) == "robust"
    paths = export_driver_bundle(track, tmp_path / "old")
    assert "kernel_profile" not in json.loads(paths["grid"].read_text())
    assert bundle_kernel_profile(paths["yaml"]) is None


def test_profile_of_kernel_params():
    assert kernel_profile_of(kernel_params("paper")) == "paper"
    assert kernel_profile_of(kernel_params("robust")) == "robust"
    assert kernel_profile_of(kernel_params("paper", margin=0.11)) == "custom"


def test_check_with_another_profile_is_refused_before_the_build():
    run = _drive("--build", "robust", "--check")
    assert run.returncode == 2
    assert run.stderr == (
        "kernel_driver: the recording was made with the paper kernel; --build robust would not reproduce it\n"
    )
    assert run.stdout == ""  # nothing built


def test_check_with_a_kernel_file_of_other_parameters_is_refused(tmp_path):
    track = load_map(LAB17 / "lab17.yaml")
    _core.ViabilityKernel.build(track.grid, kernel_params("paper", margin=0.11)).save(str(tmp_path / "k.kernel"))
    run = _drive("--kernel", str(tmp_path / "k.kernel"), "--check")
    assert run.returncode == 2
    assert run.stderr.splitlines() == [
        f"kernel_driver: the recording was made with the paper kernel; the kernel {tmp_path / 'k.kernel'} "
        "(custom parameters) would not reproduce it"
    ]


@pytest.mark.parametrize("extra", [(), ("--check",)])
def test_the_recorded_profile_reproduces_or_runs(extra):
    run = _drive("--build", "paper", *extra)
    assert run.returncode == 0, run.stderr
    if extra:
        assert "decisions equal to the recorded ones: 150 / 150" in run.stdout


def test_without_check_another_profile_runs():
    assert _drive("--build", "robust").returncode == 0
