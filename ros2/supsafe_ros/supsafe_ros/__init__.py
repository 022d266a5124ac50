"""Executables of the colcon package: thin wrappers over supsafe.ros2.node (the supsafe Python
package must be installed in the ROS Python)."""

import sys


def main_train(argv=None) -> int:
    from supsafe.ros2.node import main_train as run

    return run(sys.argv if argv is None else argv)


def main_drive(argv=None) -> int:
    from supsafe.ros2.node import main_drive as run

    return run(sys.argv if argv is None else argv)
