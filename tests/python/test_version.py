"""The version is written once, in CMakeLists.txt's project() line; everything that states it agrees:
the Python package metadata (pyproject.toml reads it with scikit-build-core's regex provider), the
extension's ``_core.__version__`` (a compile definition), and the ROS 2 package (package.xml must
repeat it as a literal; setup.py reads it)."""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from email.parser import Parser
from importlib import metadata
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    tomllib = pytest.importorskip("tomli")

import supsafe
from supsafe import _core

ROOT = Path(__file__).resolve().parents[2]
ROS_PACKAGE = ROOT / "ros2" / "supsafe_ros"


def cmake_version() -> str:
    text = (ROOT / "CMakeLists.txt").read_text(encoding="utf-8")
    found = re.findall(r"^project\(supsafe\s+VERSION\s+([0-9]+\.[0-9]+\.[0-9]+)\b", text, flags=re.MULTILINE)
    assert len(found) == 1, "CMakeLists.txt must have one project(supsafe VERSION x.y.z ...) line"
    return found[0]


def test_the_extension_reports_the_cmake_version():
    assert _core.__version__ == cmake_version()
    assert supsafe.__version__ == cmake_version()


def test_pyproject_takes_the_version_from_cmakelists():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"]
    assert "version" in project["project"]["dynamic"]
    provider = project["tool"]["scikit-build"]["metadata"]["version"]
    assert provider["provider"] == "scikit_build_core.metadata.regex"
    assert provider["input"] == "CMakeLists.txt"
    match = re.search(provider["regex"], (ROOT / "CMakeLists.txt").read_text(encoding="utf-8"))
    assert match is not None and match.group("value") == cmake_version()


def test_the_wheel_metadata_has_the_cmake_version(tmp_path, monkeypatch):
    build = pytest.importorskip("scikit_build_core.build")
    monkeypatch.chdir(ROOT)
    dist_info = build.prepare_metadata_for_build_wheel(str(tmp_path))
    metadata = Parser().parsestr((tmp_path / dist_info / "METADATA").read_text(encoding="utf-8"))
    assert metadata["Name"] == "supsafe"
    assert metadata["Version"] == cmake_version()


def test_the_ros2_package_xml_repeats_the_cmake_version():
    assert ET.parse(ROS_PACKAGE / "package.xml").getroot().findtext("version") == cmake_version()


def test_the_ros2_setup_reads_the_cmake_version():
    # setup.py runs setup() when imported: take only its version function and run that.
    source = (ROS_PACKAGE / "setup.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    func = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "supsafe_version")
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.keyword) and n.arg == "version")
    assert isinstance(call.value, ast.Call) and getattr(call.value.func, "id", None) == "supsafe_version"
    namespace: dict = {"HERE": ROS_PACKAGE, "re": re, "metadata": metadata}
    exec(compile(ast.Module(body=[func], type_ignores=[]), str(ROS_PACKAGE / "setup.py"), "exec"), namespace)
    try:
        installed = metadata.version("supsafe")
    except metadata.PackageNotFoundError:
        installed = None
    # Installed: the installed package's version (its own metadata test is the wheel test above).
    assert namespace["supsafe_version"]() == (installed or cmake_version())
