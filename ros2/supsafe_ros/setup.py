"""colcon (ament_python) package supsafe_ros: `ros2 run supsafe_ros train|drive`, `ros2 launch
supsafe_ros supsafe_train.launch.py`. The node itself is supsafe.ros2.node from the supsafe Python
package, which must be installed in the same Python (`python3 -m pip install <repo>`). Every file
this package installs lies inside it (data_files are relative to this directory), so the package
builds wherever it is copied: `cp -r ros2/supsafe_ros ~/ws/src/ && colcon build`."""

import re
from importlib import metadata
from pathlib import Path

from setuptools import setup

PACKAGE = "supsafe_ros"
HERE = Path(__file__).resolve().parent


def supsafe_version() -> str:
    """The version of supsafe (written once, in the repository's CMakeLists.txt): the installed
    package's, or read from CMakeLists.txt when supsafe is not installed and this package sits in
    the repository, else package.xml's, which repeats it as a literal (a copy in a workspace;
    tests/python/test_version.py checks that they agree)."""
    try:
        return metadata.version("supsafe")
    except metadata.PackageNotFoundError:
        pass
    cmake = HERE.parents[1] / "CMakeLists.txt"
    if cmake.is_file():
        found = re.search(r"project\(supsafe\s+VERSION\s+([0-9.]+)", cmake.read_text(encoding="utf-8"))
        if found:
            return found.group(1)
    return re.search(r"<version>\s*([0-9.]+)\s*</version>", (HERE / "package.xml").read_text(encoding="utf-8")).group(1)


setup(
    name=PACKAGE,
    version=supsafe_version(),
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", ["launch/supsafe_train.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="ROS 2 node of supsafe: online training under a safety supervisor on an F1Tenth car",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "train = supsafe_ros:main_train",
            "drive = supsafe_ros:main_drive",
        ],
    },
)
