"""The launch file exposes every node parameter with the node's default and type. Read by parsing
(no rclpy, no launch packages here)."""

from __future__ import annotations

import ast
from pathlib import Path

from supsafe.ros2.node import DEFAULTS

LAUNCH = Path(__file__).resolve().parents[3] / "ros2" / "supsafe_ros" / "launch" / "supsafe_train.launch.py"


def _launch_parameters() -> list:
    tree = ast.parse(LAUNCH.read_text(encoding="utf-8"))
    table = next(n.value for n in tree.body if isinstance(n, ast.Assign)
                 and any(getattr(t, "id", None) == "PARAMETERS" for t in n.targets))
    rows = []
    for row in table.elts:
        name, default, kind, text = row.elts
        rows.append((ast.literal_eval(name), ast.literal_eval(default), kind.id, ast.literal_eval(text)))
    return rows


def _as_launch_text(value) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def test_every_node_parameter_is_a_launch_argument_with_the_nodes_default_and_type():
    rows = _launch_parameters()
    assert [name for name, *_ in rows] == list(DEFAULTS), "the launch file's parameters are not the node's"
    for name, default, kind, text in rows:
        assert default == _as_launch_text(DEFAULTS[name]), name
        assert kind == type(DEFAULTS[name]).__name__, name
        assert text.strip(), name
        # the text the launch argument carries reads back as the node's value
        parsed = (default == "true") if kind == "bool" else {"int": int, "float": float, "str": str}[kind](default)
        assert parsed == DEFAULTS[name], name


def test_the_launch_file_passes_every_parameter_typed_and_declares_the_role():
    source = LAUNCH.read_text(encoding="utf-8")
    assert 'DeclareLaunchArgument("role"' in source
    assert "ParameterValue(LaunchConfiguration(name), value_type=kind) for name, _, kind, _ in PARAMETERS" in source
    assert "import supsafe" not in source and "from supsafe" not in source  # the launch file needs no supsafe
