"""`supsafe ros2 train|drive ... --ros-args -p NAME:=VALUE`, as the help and docs/ros2.md say: everything from
the first --ros-args on goes to rclpy untouched (argparse called -p unrecognized before), `-- --ros-args ...`
still works, and rclpy gets the same list both ways. rclpy is not needed: run_node is replaced."""

from __future__ import annotations

import pytest

from supsafe.cli.main import main
from supsafe.ros2 import node

ROS = ["--ros-args", "-p", "trainer_mode:=process", "-r", "/scan:=/front/scan", "-p", "map:=lab17"]
ROLES = {"train": [], "drive": ["--agent", "a.pt"]}


@pytest.fixture
def started(monkeypatch):
    """What run_node was called with, per call."""
    calls: list = []
    monkeypatch.setattr(node, "run_node",
                        lambda role, overrides, ros_args=None: calls.append((role, overrides, ros_args)) or 0)
    return calls


@pytest.mark.parametrize("role", ROLES)
@pytest.mark.parametrize("separator", [[], ["--"]], ids=["plain", "after --"])
def test_ros_args_reach_rclpy_untouched(role, separator, started):
    assert main(["ros2", role, "--map", "lab17", "--speed", "1.5", *ROLES[role], *separator, *ROS]) == 0
    ((got_role, overrides, ros_args),) = started
    assert got_role == role and ros_args == ROS
    assert overrides["map"] == "lab17" and overrides["speed"] == 1.5  # supsafe's own options still parsed


@pytest.mark.parametrize("role", ROLES)
def test_options_after_ros_args_are_rclpys(role, started):
    """As on `ros2 run`: what follows --ros-args is never supsafe's, even a name that looks like its option."""
    assert main(["ros2", role, *ROLES[role], "--ros-args", "--log-level", "debug", "--speed", "3"]) == 0
    ((_, overrides, ros_args),) = started
    assert ros_args == ["--ros-args", "--log-level", "debug", "--speed", "3"] and "speed" not in overrides


def test_no_ros_args_is_none(started):
    assert main(["ros2", "train", "--map", "lab17"]) == 0
    assert started[0][2] is None


@pytest.mark.parametrize("argv, words", [
    (["ros2", "train", "stray"], "unrecognized arguments: stray (ROS arguments follow --ros-args)"),
    (["ros2", "train", "--", "-p", "map:=lab17"], "unrecognized arguments: -p map:=lab17"),
    (["ros2", "wiretest", "--ros-args", "-p", "x:=1"], "unrecognized arguments: --ros-args"),
])
def test_anything_else_is_a_one_line_usage_error(argv, words, started, capsys):
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(err) == 1 and words in err[0], err
    assert started == []


def test_resume_refuses_the_run_directory_as_a_ros_parameter_in_either_form(tmp_path, started, capsys):
    for separator in ([], ["--"]):
        assert main(["ros2", "train", "-o", str(tmp_path), "--resume", *separator,
                     "--ros-args", "-p", f"out_dir:={tmp_path}"]) == 2
        assert "not as a ROS parameter" in capsys.readouterr().err
    assert started == []


def test_the_help_says_where_ros_args_go(capsys):
    assert main(["ros2", "train", "--help"]) == 0
    assert "--ros-args -p NAME:=VALUE" in " ".join(capsys.readouterr().out.split())
