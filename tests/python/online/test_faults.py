"""Faults injected into the online loop (issue 14, item 4): each scenario of supsafe.online.faults as
its own test, the fixes the scenarios found (a frozen pose, a failed checkpoint, logs written
atomically), and `supsafe faults --json`. Clocks are simulated."""

import errno
import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from lab17_fixtures import lab17_paper_kernel, lab17_track  # noqa: F401 (fixtures: kernel, track)
from supsafe import _core
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.online.config import OnlineConfig
from supsafe.online.faults import SCENARIOS, FaultSetup, run_scenario
from supsafe.online.process_backend import MIRROR_EVERY, ProcessBackend
from supsafe.online.recording import write_columns
from supsafe.online.trainer import OnlineTrainer
from supsafe.rl.td3 import TD3, TD3Config


@pytest.fixture(scope="module")
def setup(track, kernel):
    return FaultSetup(track, kernel)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_loop_survives_the_fault(setup, name):
    out = run_scenario(name, setup)
    assert out["problems"] == [] and out["passed"], out
    assert out["unsupervised_commands"] == 0
    if name != "killed":
        t = out["transitions"]
        assert t["stored"] >= t["expected_up_to_fault"] > 0
        assert t["expected"] == t["handed_over"] == t["stored"]
    if SCENARIOS[name]().cuts_data:
        assert out["ends"] == "stopped" and out["drove_after_fault_s"] <= 0.2 + 1e-9


def trainer_of(kernel, track):
    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=0))
    return OnlineTrainer(agent, _core.Supervisor(kernel, track.centerline), track.centerline,
                         OnlineConfig(learning_starts=0), clock=lambda: 0.0)


def test_a_frozen_pose_is_refused_while_the_car_moves_not_while_it_stands(kernel, track):
    tr = trainer_of(kernel, track)
    tr.observe_pose(1.0, 2.0, 0.3, 0.0, speed=2.0)
    with pytest.raises(SupsafeError, match="froze"):
        tr.observe_pose(1.0, 2.0, 0.3, 0.025, speed=2.0)
    assert tr.estimator.stamp == 0.0  # changed nothing: the watchdog ages the last real pose
    with pytest.raises(SupsafeError, match="froze"):
        tr.observe_pose(1.0, 2.0, 0.3, 0.05, speed=2.0)  # still frozen: a refused repeat does not end it
    tr.observe_pose(1.05, 2.0, 0.3, 0.075, speed=2.0)  # it moves again: accepted
    tr.observe_pose(1.05, 2.0, 0.3, 5.0, speed=2.0)  # the same pose seconds later is a measurement
    still = trainer_of(kernel, track)
    still.observe_pose(1.0, 2.0, 0.3, 0.0, speed=0.0)
    still.observe_pose(1.0, 2.0, 0.3, 0.025, speed=0.0)  # a car standing still repeats its pose
    assert still.estimator.stamp == 0.025


def test_a_checkpoint_on_a_full_disk_fails_alone(kernel, track, tmp_path, monkeypatch):
    tr = trainer_of(kernel, track)
    tr.start()
    try:
        def full(*_a, **_k):
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(tr.agent, "save", full)
        with pytest.raises(SupsafeError, match="No space left"):
            tr.checkpoint(tmp_path / "c.pt", wait=True)
        tr.checkpoint(tmp_path / "c.pt", wait=False)  # saved by the worker between its updates
        limit = time.monotonic() + 10.0
        while tr.failed_checkpoints < 2 and time.monotonic() < limit:
            time.sleep(0.005)
        monkeypatch.undo()
        tr.checkpoint(tmp_path / "c.pt", wait=True)  # the worker lived on: the next one is written
    finally:
        tr.stop()
    assert (tmp_path / "c.pt").is_file()
    assert tr.failed_checkpoints == tr.summary()["failed_checkpoints"] == 2


def test_logs_are_written_atomically(tmp_path):
    path = tmp_path / "ticks.csv"
    write_columns(path, {"a": np.arange(3)})
    before = path.read_text()

    class Dies:
        def __len__(self):
            return 3

        def __getitem__(self, i):
            if i == 1:
                raise KeyboardInterrupt  # the run dies half way
            return i

    with pytest.raises(KeyboardInterrupt):
        write_columns(path, {"a": Dies()})
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ticks.csv"]


def test_cli_faults_json(capsys):
    rc = main(["faults", "--json", "--scenario", "scans_stop", "--scenario", "pose_jumps"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0 and len(lines) == 3
    assert lines[0].startswith("ok   scans_stop")
    out = json.loads(lines[-1])
    assert set(out) == {"scenarios", "passed", "failed"} and (out["passed"], out["failed"]) == (2, 0)
    first = out["scenarios"][0]
    assert first["name"] == "scans_stop" and first["ends"] == "stopped" and first["unsupervised_commands"] == 0
    assert first["first_command_after_fault"]["source"] in ("agent", "intervened")
    assert main(["faults", "--scenario", "no_such_fault"]) == 2


def test_a_killed_trainer_process_hangs_nothing_and_keeps_every_transition():
    """SIGKILL the child of trainer_mode process: granting updates afterwards returns at once (a
    multiprocessing Event's set() waited forever for the dead waiter), stop() says how it died, and
    the control process's buffer holds every transition pushed, also those past its bulk copies."""
    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=0))
    buffer = agent.make_buffer()
    backend = ProcessBackend(agent, buffer, learning_starts=0, backlog_limit=8)
    rng = np.random.default_rng(0)
    n = 2 * MIRROR_EVERY + 37
    obs = rng.standard_normal((n + 1, 20)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    terminated = rng.random(n) < 0.3
    try:
        for k in range(n):
            assert backend.push(obs[k], actions[k], -float(terminated[k]), obs[k + 1], bool(terminated[k]))
            backend.grant(1, cap=True)
        limit = time.monotonic() + 60.0
        while backend.updates == 0 and time.monotonic() < limit:  # the child starts in real time
            time.sleep(0.01)
        assert backend.updates > 0
        os.kill(backend.pid, signal.SIGKILL)
        os.waitid(os.P_PID, backend.pid, os.WEXITED | os.WNOWAIT)
        granted = threading.Thread(target=backend.grant, args=(1, True), daemon=True)
        granted.start()
        granted.join(5.0)
        assert not granted.is_alive(), "grant() hangs after the child died"
        assert not backend.alive() and backend.death() == "killed by SIGKILL"
        with pytest.raises(SupsafeError, match="killed by SIGKILL"):
            backend.checkpoint("unused.pt", {}, wait=True)
    finally:
        t0 = time.monotonic()
        with pytest.raises(SupsafeError, match="died"):
            backend.stop(agent, buffer)
        assert time.monotonic() - t0 < 5.0
    got = buffer.transitions()
    assert len(buffer) == backend.mirrored == n
    np.testing.assert_array_equal(got.obs, obs[:-1])
    np.testing.assert_array_equal(got.next_obs, obs[1:])
    np.testing.assert_array_equal(got.action, actions)
    np.testing.assert_array_equal(got.terminated[:, 0], terminated.astype(np.float32))
