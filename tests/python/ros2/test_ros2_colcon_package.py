"""The colcon package (ros2/supsafe_ros) as a ROS 2 user meets it: copied into a workspace's src/, it
builds on its own — every file it installs lies inside it. colcon and ament are not installable
here, so the build is setuptools' (what colcon's ament_python build runs) through ``pip wheel``."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PACKAGE = ROOT / "ros2" / "supsafe_ros"


def _copy_into_workspace(tmp_path: Path) -> Path:
    dest = tmp_path / "ws" / "src" / "supsafe_ros"
    shutil.copytree(PACKAGE, dest, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    return dest


def _setup_arguments(package_dir: Path, monkeypatch) -> dict:
    """The keyword arguments setup.py passes to setuptools.setup, run from ``package_dir``."""
    import runpy

    import setuptools

    captured: dict = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kw: captured.update(kw))
    monkeypatch.chdir(package_dir)
    runpy.run_path(str(package_dir / "setup.py"), run_name="__main__")
    return captured


def test_every_data_file_is_inside_the_package(tmp_path, monkeypatch):
    copy = _copy_into_workspace(tmp_path)
    kwargs = _setup_arguments(copy, monkeypatch)
    files = [f for _, group in kwargs["data_files"] for f in group]
    assert "launch/supsafe_train.launch.py" in files and "package.xml" in files
    for f in files:
        assert not Path(f).is_absolute() and ".." not in Path(f).parts, f"{f} points outside the package"
        assert (copy / f).is_file(), f"{f} is not in the copied package"
    xml_version = re.search(r"<version>([0-9.]+)</version>", (copy / "package.xml").read_text()).group(1)
    assert kwargs["version"] == xml_version


def test_a_copied_package_builds_with_its_launch_file_and_executables(tmp_path):
    pytest.importorskip("setuptools")
    pytest.importorskip("wheel")
    copy = _copy_into_workspace(tmp_path)
    out = tmp_path / "wheel"
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                          "-w", str(out), str(copy)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (wheel,) = out.glob("supsafe_ros-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        data = {n.split(".data/data/", 1)[1] for n in names if ".data/data/" in n}
        assert data == {"share/ament_index/resource_index/packages/supsafe_ros", "share/supsafe_ros/package.xml",
                        "share/supsafe_ros/launch/supsafe_train.launch.py"}
        launch = next(n for n in names if n.endswith("launch/supsafe_train.launch.py"))
        assert z.read(launch) == (PACKAGE / "launch" / "supsafe_train.launch.py").read_bytes()
        entry_points = z.read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "train = supsafe_ros:main_train" in entry_points and "drive = supsafe_ros:main_drive" in entry_points
    # colcon installs the executables where `ros2 run supsafe_ros train` looks
    assert "install_scripts=$base/lib/supsafe_ros" in (copy / "setup.cfg").read_text()
