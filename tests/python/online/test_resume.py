"""`supsafe ros2 train --resume` (issue 14, item 4): a node run killed or stopped continues from its run
directory's last checkpoint, agent and replay buffer, and a directory without one is refused in one
line before ROS starts. rclpy is not needed: the node's session is built as run_node builds it."""

import numpy as np
import pytest

from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.online import messages as M
from supsafe.online.resume import SESSION_LOGS, resume_checkpoint, set_aside_session_logs
from supsafe.rl.checkpoint import load_checkpoint
from supsafe.ros2 import node
from supsafe.track.maps import load_map

PARAMS = {"map": "lab17", "kernel_profile": "paper", "updates_per_tick": 2}


def drive(session, ticks: int, t0: float = 0.0) -> None:
    """The node's callbacks on a fake car rolling along the x axis; training time-sliced between ticks."""
    x, y, yaw = load_map("lab17").start_pose
    clock = session.trainer.clock
    for k in range(ticks):
        now = t0 + 0.1 * k
        session.bridge.on_scan(M.make_laser_scan(np.full(1080, 1.2), -2.35, 4.7 / 1079, 0.0, 30.0, now), now)
        session.bridge.on_odom(M.make_odometry(x + 0.2 * k, y, yaw, now, vx=2.0), now)
        session.bridge.tick(now)
        session.trainer.train_until(clock() + 1.0)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))


@pytest.fixture
def fake_node(monkeypatch):
    """run_node without ROS: build the session from the CLI's overrides, drive 10 ticks, save as at shutdown."""
    runs = []

    def run_node(role, overrides, ros_args=None):
        t = [0.0]
        session = node.build_session(role, overrides, clock=lambda: t[0])
        runs.append({"overrides": dict(overrides), "buffer_at_start": len(session.trainer.buffer),
                     "updates_at_start": session.trainer.agent.updates})
        drive(session, 10, t0=100.0)
        session.save(final=True)
        return 0

    monkeypatch.setattr(node, "run_node", run_node)
    return runs


def test_ros2_train_resume_continues_from_the_last_checkpoint(tmp_path, cache, fake_node):
    run = tmp_path / "run"
    t = [0.0]
    first = node.build_session("train", {**PARAMS, "out_dir": str(run)}, clock=lambda: t[0])
    drive(first, 30)
    first.save(final=True)
    before = load_checkpoint(run / "checkpoint.pt")
    assert len(before.buffer) == 29 and before.agent.updates > 0

    assert main(["ros2", "train", "--map", "lab17", "--kernel-profile", "paper", "--updates-per-tick", "2",
                 "-o", str(run), "--resume"]) == 0
    (resumed,) = fake_node
    assert resumed["overrides"]["agent"] == str(run / "checkpoint.pt")
    assert (resumed["buffer_at_start"], resumed["updates_at_start"]) == (29, before.agent.updates)
    after = load_checkpoint(run / "checkpoint.pt")
    assert len(after.buffer) == 29 + 9  # the resumed run's first tick closes no transition
    assert after.agent.updates > before.agent.updates
    np.testing.assert_array_equal(after.buffer.transitions().obs[:29], before.buffer.transitions().obs)
    # the first session's logs were set aside, not overwritten by the resumed one's
    first_ticks = (run / "ticks.session1.csv").read_text().splitlines()
    assert len(first_ticks) == 1 + 30 and len((run / "ticks.csv").read_text().splitlines()) == 1 + 10
    assert {p.name for p in run.iterdir()} == {"checkpoint.pt", *SESSION_LOGS,
                                               *(n.replace(".", ".session1.") for n in SESSION_LOGS)}


def test_set_aside_session_logs_numbers_the_sessions(tmp_path):
    assert set_aside_session_logs(tmp_path) == []
    for k in (1, 2):
        (tmp_path / "ticks.csv").write_text(f"session {k}")
        (tmp_path / "summary.json").write_text("{}")
        moved = set_aside_session_logs(tmp_path)
        assert sorted(p.name for p in moved) == [f"summary.session{k}.json", f"ticks.session{k}.csv"]
    assert (tmp_path / "ticks.session2.csv").read_text() == "session 2"


def test_ros2_train_resume_refuses_a_directory_without_a_checkpoint(tmp_path, capsys, cache, fake_node):
    empty = tmp_path / "empty"
    empty.mkdir()
    for argv, words in ((["-o", str(empty)], "has no checkpoint.pt"),
                        (["-o", str(tmp_path / "missing")], "there is no run directory"),
                        (["-o", str(empty), "--agent", "a.pt"], "either --resume"),
                        (["-o", str(empty), "--", "--ros-args", "-p", f"out_dir:={tmp_path}"],
                         "not as a ROS parameter")):
        assert main(["ros2", "train", "--map", "lab17", "--resume", *argv]) == 2
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln]
        assert len(err) == 1 and words in err[0], err
    assert fake_node == []  # refused before the node was built


def test_resume_refuses_an_agent_without_a_buffer(tmp_path):
    from supsafe.rl.td3 import TD3, TD3Config

    TD3(20, 1, TD3Config.car(seed=0)).save(tmp_path / "checkpoint.pt")
    with pytest.raises(SupsafeError, match="no replay buffer"):
        resume_checkpoint(tmp_path)
    (tmp_path / "checkpoint.pt").write_bytes(b"half a checkpoint")
    with pytest.raises(SupsafeError):
        resume_checkpoint(tmp_path)
