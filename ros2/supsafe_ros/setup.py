"""colcon (ament_python) package supsafe_ros: `ros2 run supsafe_ros train|drive`, `ros2 launch
supsafe_ros supsafe_train.launch.py`. The node itself is supsafe.ros2.node from the supsafe Python
package, which must be installed in the same Python (`python3 -m pip install <repo>`); the launch
file is the one the package ships (python/supsafe/ros2/launch/)."""

import re
from importlib import metadata
from pathlib import Path

from setuptools import setup

PACKAGE = "supsafe_ros"
HERE = Path(__file__).resolve().parent
LAUNCH = HERE.parents[1] / "python" / "supsafe" / "ros2" / "launch" / "supsafe_train.launch.py"


def supsafe_version() -> str:
    """The version of supsafe (written once, in the repository's CMakeLists.txt): the installed
    package's, or read from CMakeLists.txt when supsafe is not installed. package.xml repeats it
    as a literal (tests/python/test_version.py checks that they agree)."""
    try:
        return metadata.version("supsafe")
    except metadata.PackageNotFoundError:
        text = (HERE.parents[1] / "CMakeLists.txt").read_text(encoding="utf-8")
        return re.search(r"project\(supsafe\s+VERSION\s+([0-9.]+)", text).group(1)


setup(
    name=PACKAGE,
    version=supsafe_version(),
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", [str(LAUNCH)]),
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
