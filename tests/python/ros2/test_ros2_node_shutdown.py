"""The node's shutdown after a fault (issue 14): a dead trainer process does not cost the final checkpoint (every
transition, from the control process's copy, with the newest agent it can reach) nor the logs, shutdown does not
hang, and the node ends with one line saying what happened; a full disk costs only the files it hits; summary.json
is written atomically. Without ROS: the session as run_node builds it, and run_node itself over a fake rclpy."""

from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time
import types

import numpy as np
import pytest

from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.online import messages as M
from supsafe.online import recording
from supsafe.rl.checkpoint import load_checkpoint
from supsafe.rl.td3 import TD3, TD3Config
from supsafe.ros2 import node
from supsafe.track.maps import load_map

PARAMS = {"map": "lab17", "kernel_profile": "paper", "updates_per_tick": 2}
LOGS = ("ticks.csv", "steps.csv", "recording.csv", "summary.json")


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))


def sensor_messages(k: int):
    """Tick k's scan and pose of a fake car rolling along lab17's start line at 2 m/s (stamps 0.1 s apart)."""
    x, y, yaw = load_map("lab17").start_pose
    now = 0.1 * k
    return (M.make_laser_scan(np.full(1080, 1.2), -2.35, 4.7 / 1079, 0.0, 30.0, now),
            M.make_odometry(x + 0.2 * k, y, yaw, now, vx=2.0), now)


def drive(session, ticks: range) -> None:
    for k in ticks:
        scan, odom, now = sensor_messages(k)
        session.bridge.on_scan(scan, now)
        session.bridge.on_odom(odom, now)
        session.bridge.tick(now)


def wait_for(condition, what: str, seconds: float = 60.0) -> None:
    end = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def kill_trainer_process(session, first_tick: int) -> int:
    """SIGKILL the trainer's process; tick on until the node's tick hears of it (as the node would). Returns the
    next tick."""
    (pid,) = session.trainer.background_ids()
    os.kill(pid, signal.SIGKILL)
    k = first_tick
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        scan, odom, now = sensor_messages(k)
        session.bridge.on_scan(scan, now)
        session.bridge.on_odom(odom, now)
        k += 1
        try:
            session.bridge.tick(now)
        except SupsafeError as exc:
            assert "killed by SIGKILL" in str(exc)
            return k
        time.sleep(0.02)
    pytest.fail("the tick never heard the trainer process died")


def test_shutdown_after_the_trainer_process_died_writes_every_transition_and_the_logs(tmp_path):
    run = tmp_path / "run"
    session = node.build_session("train", {**PARAMS, "out_dir": str(run)}, clock=lambda: 0.0)
    tr = session.trainer
    tr.start("process")
    drive(session, range(20))
    wait_for(lambda: tr.updates > 0, "the trainer process's first updates")
    assert session.save() == ""  # the periodic checkpoint: the child writes it, the node does not wait
    wait_for(lambda: (run / "checkpoint.pt").exists(), "the periodic checkpoint")
    periodic = load_checkpoint(run / "checkpoint.pt")
    assert periodic.agent.updates > 0
    drive(session, range(20, 35))
    kill_trainer_process(session, 35)
    handed = tr.transitions
    assert handed > len(periodic.buffer)

    t0 = time.monotonic()
    line = session.save(final=True)
    assert time.monotonic() - t0 < 10.0  # the dead process answers at once
    assert "\n" not in line and "killed by SIGKILL" in line, line
    assert f"checkpoint.pt holds the agent of the last checkpoint ({periodic.agent.updates} updates) and all " \
           f"{handed} transitions" in line and "the logs are written" in line, line
    final = load_checkpoint(run / "checkpoint.pt")
    assert len(final.buffer) == handed  # every transition up to the fault
    np.testing.assert_array_equal(final.buffer.transitions().obs[:len(periodic.buffer)],
                                  periodic.buffer.transitions().obs)
    assert final.agent.updates == periodic.agent.updates
    np.testing.assert_array_equal(final.agent.actor.data.numpy(), periodic.agent.actor.data.numpy())
    summary = json.loads((run / "summary.json").read_text())
    assert "killed by SIGKILL" in summary["trainer_error"] and summary["not_written"] == []
    assert summary["final_checkpoint"].endswith(f"all {handed} transitions")
    assert len((run / "ticks.csv").read_text().splitlines()) == 1 + tr.ticks - 1  # the tick that raised has none
    assert {p.name for p in run.iterdir()} == {"checkpoint.pt", *LOGS}


def test_without_a_checkpoint_of_its_own_the_session_saves_the_agent_it_holds(tmp_path):
    """The trainer process died before its first checkpoint: the transitions are saved with the agent the control
    process holds (the one the process started from); an older run's checkpoint there is not taken for it."""
    run = tmp_path / "run"
    run.mkdir()
    older = TD3(20, 1, TD3Config.car(seed=3))
    older.updates = 10_000
    older.save(run / "checkpoint.pt")
    session = node.build_session("train", {**PARAMS, "out_dir": str(run)}, clock=lambda: 0.0)
    session.trainer.start("process")
    drive(session, range(10))
    kill_trainer_process(session, 10)
    line = session.save(final=True)
    assert "this process's agent (0 updates) and all" in line, line
    final = load_checkpoint(run / "checkpoint.pt")
    assert final.agent.updates == 0 and len(final.buffer) == session.trainer.transitions


def test_a_full_disk_at_shutdown_costs_only_the_files_it_hits(tmp_path, monkeypatch):
    run = tmp_path / "run"
    session = node.build_session("train", {**PARAMS, "out_dir": str(run)}, clock=lambda: 0.0)
    drive(session, range(10))

    def full(*_a, **_kw):
        raise OSError(28, "No space left on device")

    real_columns = recording.write_columns
    monkeypatch.setattr(TD3, "save", full)
    monkeypatch.setattr(recording, "write_columns",
                        lambda path, cols: full() if path.name == "ticks.csv" else real_columns(path, cols))
    line = session.save(final=True)
    assert line == ("not written: checkpoint.pt ([Errno 28] No space left on device), "
                    "ticks.csv ([Errno 28] No space left on device)"), line
    assert {p.name for p in run.iterdir()} == {"steps.csv", "recording.csv", "summary.json"}
    summary = json.loads((run / "summary.json").read_text())
    assert len(summary["not_written"]) == 2 and summary["trainer_error"] is None


def test_summary_json_is_written_atomically(tmp_path, monkeypatch):
    run = tmp_path / "run"
    session = node.build_session("drive", {**PARAMS, "out_dir": str(run), "agent": _agent_file(tmp_path)},
                                 clock=lambda: 0.0)
    drive(session, range(5))
    run.mkdir()
    (run / "summary.json").write_text('{"earlier": "session"}\n')

    def killed_before_the_rename(src, dst):
        raise OSError("killed")

    monkeypatch.setattr(recording.os, "replace", killed_before_the_rename)
    monkeypatch.setattr(type(run), "write_text", lambda *a, **kw: pytest.fail("a plain write_text"))
    line = session.save(final=True)
    assert "summary.json (killed)" in line
    assert (run / "summary.json").read_text() == '{"earlier": "session"}\n'  # whole, not half of the new one
    assert [p.name for p in run.iterdir()] == ["summary.json"]  # no temporary file left behind
    monkeypatch.undo()
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    assert session.save(final=True) == ""
    assert json.loads((run / "summary.json").read_text())["role"] == "drive"


def _agent_file(tmp_path) -> str:
    path = tmp_path / "agent.pt"
    TD3(20, 1, TD3Config.car(seed=0)).save(path)
    return str(path)


# ---- run_node over a fake rclpy ------------------------------------------------------------------------------
class _FakeRos:
    """Just enough of rclpy for run_node: parameters from ``-p NAME:=VALUE`` of the arguments rclpy.init gets, and a
    spin that plays ``script(node)`` and ends as Ctrl-C does."""

    def __init__(self, script) -> None:
        self.script, self.init_args, self.logged, self.published = script, None, [], []
        self.now = 0.0
        self.transitions = 0  #: the transitions handed to the trainer when the script ended

    def modules(self) -> dict:
        ros = self
        rclpy = types.ModuleType("rclpy")
        rclpy.init = lambda args=None: setattr(ros, "init_args", list(args or []))
        rclpy.ok = lambda: True
        rclpy.shutdown = lambda: None

        def spin(n):
            ros.script(n, ros)
            raise KeyboardInterrupt

        rclpy.spin = spin

        class Node:
            def __init__(self, name: str) -> None:
                args = ros.init_args or []
                self.given = dict(args[i + 1].split(":=", 1) for i, a in enumerate(args) if a == "-p")
                self.values, self.subscriptions, self.timers = {}, {}, []

            def declare_parameter(self, name, default):
                text = self.given.get(name)
                self.values[name] = default if text is None else type(default)(text)

            def get_parameter(self, name):
                return types.SimpleNamespace(value=self.values[name])

            def create_publisher(self, _type, _topic, _qos):
                return types.SimpleNamespace(publish=ros.published.append)

            def create_subscription(self, _type, topic, callback, _qos):
                self.subscriptions[topic] = callback

            def create_timer(self, period, callback):
                timer = types.SimpleNamespace(period=period, callback=callback, reset=lambda: None)
                self.timers.append(timer)
                return timer

            def get_logger(self):
                return types.SimpleNamespace(**{level: (lambda msg, level=level, **_kw: ros.logged.append((level, msg)))
                                                for level in ("info", "warn", "error")})

            def get_clock(self):
                return types.SimpleNamespace(now=lambda: types.SimpleNamespace(nanoseconds=int(ros.now * 1e9)))

            def destroy_node(self):
                pass

        rclpy_node = types.ModuleType("rclpy.node")
        rclpy_node.Node = Node
        qos = types.ModuleType("rclpy.qos")
        qos.QoSProfile = lambda **kw: kw
        for name in ("DurabilityPolicy", "HistoryPolicy", "ReliabilityPolicy"):
            setattr(qos, name, types.SimpleNamespace(VOLATILE=0, KEEP_LAST=0, RELIABLE=0, BEST_EFFORT=1))
        msgs = {}
        for package, name in (("ackermann_msgs", "AckermannDriveStamped"), ("nav_msgs", "Odometry"),
                              ("sensor_msgs", "LaserScan")):
            msgs[package] = types.ModuleType(package)
            msgs[f"{package}.msg"] = module = types.ModuleType(f"{package}.msg")
            setattr(module, name, None)
        msgs["ackermann_msgs.msg"].AckermannDriveStamped = lambda: M.make_drive(0.0, 0.0, 0.0)
        return {"rclpy": rclpy, "rclpy.node": rclpy_node, "rclpy.qos": qos, **msgs}


def _dead_trainer_script(n, ros) -> None:
    """Drive 20 ticks, kill the trainer's process, tick on until the node says so (it stops the car) and 5 more,
    let the periodic checkpoint timer fire once after the death (logged, not raised)."""
    tick_timer, checkpoint_timer = n.timers[0], n.timers[2]

    def tick(k: int) -> None:
        scan, odom, ros.now = sensor_messages(k)
        n.subscriptions["/pf/pose/odom"](odom)
        n.subscriptions["/scan"](scan)
        tick_timer.callback()

    for k in range(20):
        tick(k)
    (pid,) = n.session.trainer.background_ids()
    os.kill(pid, signal.SIGKILL)
    k, end = 20, time.monotonic() + 10.0
    while not any("killed by SIGKILL" in msg for _, msg in ros.logged):
        assert time.monotonic() < end, "the tick never heard the trainer process died"
        tick(k)
        k += 1
        time.sleep(0.02)
    for j in range(k, k + 5):
        tick(j)
    checkpoint_timer.callback()
    ros.transitions = n.session.trainer.transitions


def test_run_node_after_the_trainer_process_died_ends_in_one_line_with_the_files(tmp_path, monkeypatch, capsys):
    ros = _FakeRos(_dead_trainer_script)
    for name, module in ros.modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(gc, "freeze", lambda: None)  # run_node's; not for the whole test session
    run = tmp_path / "run"
    t0 = time.monotonic()
    assert main(["ros2", "train", "--map", "lab17", "--kernel-profile", "paper", "-o", str(run), "--ros-args",
                 "-p", "trainer_mode:=process", "-p", "updates_per_tick:=2"]) == 2
    assert time.monotonic() - t0 < 60.0
    assert ros.init_args == ["--ros-args", "-p", "trainer_mode:=process", "-p", "updates_per_tick:=2"]
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("supsafe: error")]
    assert ros.transitions >= 19  # 20 driving ticks before the kill, and the ticks until the loop heard of it
    assert len(err) == 1 and "killed by SIGKILL" in err[0] and f"all {ros.transitions} transitions" in err[0], err
    errors = [msg for level, msg in ros.logged if level == "error"]
    assert any(m.startswith("checkpoint not written: the online trainer's process died") for m in errors), errors
    # after the death every command is a stop, the last one too
    assert all(d.drive.speed == 0.0 for d in ros.published[-6:])
    assert len(load_checkpoint(run / "checkpoint.pt").buffer) == ros.transitions
    assert {p.name for p in run.iterdir()} == {"checkpoint.pt", *LOGS}
    assert gc.isenabled()
