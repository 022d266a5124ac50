"""Faults injected into the online loop (issue 14): each scenario drives the supervised online trainer
through the :class:`~supsafe.online.bridge.MessageBridge` — the path the ROS 2 node and the real-time
driver share — over a simulated car (:class:`~supsafe.sim.reality.RealityEnv`) on a simulated clock,
injects one fault at a known time and checks what the issue asks:

* every command sent is a decision of the supervisor: the agent's action through its check
  (``agent``, ``intervened``), its safe action (``deadline``) or a stop (speed 0: ``watchdog``,
  ``no_safe_action``, ``invalid_input``, ``training_stop``, or ``error_stop`` — the node's stop when a
  tick raises); the drive message the car gets is the trainer's command, finite;
* when the fault cuts the good data (scans stop, a bad pose, a clock jump), no command drives on data
  older than the watchdog's ``watchdog_s`` (0.2 s) and the car ends stopped; otherwise it stays
  supervised; the simulated car never touches a wall;
* every transition up to the fault is in the replay buffer: the transitions the command records
  imply (an agent step closed by the next tick that is neither a watchdog stop nor an error) are the
  ones the trainer handed over and the buffer stores.

``killed`` emulates a process killed while it writes its checkpoint and logs (the writer dies half
way) and resumes as ``supsafe ros2 train --resume`` does (the node's ``agent`` parameter: the run
directory's last checkpoint, with its buffer). ``trainer_process_dies`` really kills the trainer's
child process (``trainer_mode`` ``process``) with SIGKILL mid-run: the car must stop, the transitions
the child had stored must still be in the control process's buffer, and the last checkpoint must load.

Clocks are simulated: a scenario runs a few simulated seconds in well under a second of CPU time
(the thread-mode ones train in a real background thread meanwhile; the process-mode one waits, in
real time, for its child to start — a few seconds).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import math
import os
import signal
import tempfile
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import _core
from ..errors import SupsafeError
from ..rl import serialization
from ..rl.checkpoint import load_checkpoint
from ..rl.td3 import TD3, TD3Config
from ..safety.kernel import kernel_params
from ..sim.reality import RealityEnv, RealityProfile
from ..track.maps import load_map
from . import messages as M
from .bridge import MessageBridge
from .config import OnlineConfig
from .driver import SimulatedClock
from .recording import save_recording, write_columns
from .resume import resume_checkpoint
from .trainer import OnlineTrainer

__all__ = ["SCENARIOS", "FaultSetup", "run_scenario", "run_scenarios", "default_setup"]

#: Base step of the simulated time line [s]: physics every 2 (0.01 s), scans and poses every 5
#: (40 Hz: the lidar and the particle filter), ticks every 20 (10 Hz).
_BASE_S = 0.005
_PHYSICS_EVERY, _SENSOR_EVERY, _TICK_EVERY = 2, 5, 20
#: Sources of a command that stops the car (speed 0) and of one that drives under the supervisor.
STOP_SOURCES = ("watchdog", "no_safe_action", "invalid_input", "training_stop", "error_stop")
DRIVING_SOURCES = ("agent", "intervened", "deadline")
#: Sources of a tick in which the agent acted (a transition waits for the next observation).
_STEP_SOURCES = ("agent", "intervened", "no_safe_action", "invalid_input")


class _Killed(BaseException):
    """The process dies here (emulated: nothing after it in the writer runs)."""


@dataclass
class FaultSetup:
    """What every scenario drives: the track, its kernel, the run's length and the fault's time."""

    track: Any
    kernel: Any
    seconds: float = 3.0
    fault_at: float = 1.5
    seed: int = 0


def default_setup(seed: int = 0) -> FaultSetup:
    """The shipped lab17 loop and its paper-profile kernel (built in about a second)."""
    track = load_map("lab17")
    return FaultSetup(track, _core.ViabilityKernel.build(track.grid, kernel_params("paper")), seed=seed)


class Fault:
    """One fault. Hooks return the sensor reading as delivered (None: not delivered)."""

    description = ""
    mode = "interleaved"  #: how training runs: ``interleaved`` (train_until), ``thread`` or ``process``
    cuts_data = False     #: the good data stops (or the trainer does): the car must stop within the watchdog's time
    stop_fails = False    #: stopping the trainer at the end must raise (its worker is gone)

    def scan(self, reading: dict, t: float, active: bool) -> list:
        return [reading]

    def odom(self, reading: dict, t: float, active: bool) -> list:
        return [reading]

    def now(self, t: float, active: bool) -> float:
        """The trainer's time base (the node's clock) at simulated time ``t``."""
        return t

    def before_tick(self, run: _Run, t: float) -> None:
        """Called before every tick, at simulated time ``t``."""

    def inject(self, run: _Run) -> None:
        """Called once, just before the first tick at or after the fault time."""

    def finish(self, run: _Run, out: dict) -> None:
        """Scenario-specific checks after the run (append to ``out['problems']``)."""


class ScansStop(Fault):
    description = "the lidar goes silent"
    cuts_data = True

    def scan(self, reading, t, active):
        return [] if active else [reading]


class PoseFreezes(Fault):
    description = "the particle filter repeats its last pose (and twist) with advancing stamps"
    cuts_data = True

    def __init__(self) -> None:
        self.frozen: dict | None = None

    def odom(self, reading, t, active):
        if not active:
            return [reading]
        if self.frozen is None:
            self.frozen = dict(reading)
        return [{**self.frozen, "stamp": reading["stamp"]}]


class PoseJumps(Fault):
    description = "relocalisation: the pose jumps 1.5 m and stays offset"

    def odom(self, reading, t, active):
        return [{**reading, "x": reading["x"] + 1.5}] if active else [reading]


class ScanNonFinite(Fault):
    description = "the scan's ranges are NaN (even beams) and inf (odd beams)"

    def scan(self, reading, t, active):
        if not active:
            return [reading]
        r = np.array(reading["ranges"], dtype=np.float64)
        r[0::2], r[1::2] = math.nan, math.inf
        return [{**reading, "ranges": r}]


class PoseNonFinite(Fault):
    description = "the pose is NaN (x) then inf (the orientation's z), alternately"
    cuts_data = True

    def __init__(self) -> None:
        self.n = 0

    def odom(self, reading, t, active):
        if not active:
            return [reading]
        self.n += 1
        return [{**reading, "x": math.nan} if self.n % 2 else {**reading, "orientation_z": math.inf}]


class OutOfOrder(Fault):
    description = "messages arrive in swapped pairs (stamps go backwards), and a 1 s old pose is replayed"

    def __init__(self) -> None:
        self.held: dict = {}
        self.history: list = []

    def _swap(self, kind: str, reading: dict, active: bool) -> list:
        held = self.held.pop(kind, None)
        if not active:
            return [r for r in (held, reading) if r is not None]
        if held is None:
            self.held[kind] = reading
            return []
        return [reading, held]  # the newer first: the second one's stamp goes backwards

    def scan(self, reading, t, active):
        return self._swap("scan", reading, active)

    def odom(self, reading, t, active):
        self.history.append(reading)
        out = self._swap("odom", reading, active)
        if active and len(self.history) > 41 and len(self.history) % 20 == 0:
            out.append(self.history[-41])  # a pose from 1 s ago, delivered last
        return out


class ClockJump(Fault):
    """The node's clock (the trainer's time base) steps by ``jump`` seconds; the sensors' stamps do not."""

    cuts_data = True

    def __init__(self, jump: float) -> None:
        self.jump = jump
        self.description = f"the node's clock jumps {'forward' if jump > 0 else 'backward'} {abs(jump):g} s"

    def now(self, t, active):
        return t + self.jump if active else t


class _FailingUpdates:
    """The agent, whose updates raise once ``armed`` (the worker's exception inside an update)."""

    def __init__(self, agent: TD3) -> None:
        self.agent = agent
        self.armed = False
        self.raised = threading.Event()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.agent, name)

    def update(self, buffer, n):
        if self.armed:
            self.raised.set()
            raise RuntimeError("injected: the update failed")
        return self.agent.update(buffer, n)


class WorkerDies(Fault):
    description = ("the trainer's worker thread dies (an exception inside an update); a checkpoint asked for "
                   "0.5 s later is still written")
    mode = "thread"
    checkpoint_after_s = 0.5

    def __init__(self) -> None:
        self.checkpoint: dict | None = None

    def before_tick(self, run, t):
        if self.checkpoint is not None or t < run.setup.fault_at + self.checkpoint_after_s - 1e-9:
            return
        # A caller waiting for a checkpoint the dead worker cannot write: it must not wait forever.
        handed_over = run.trainer.transitions
        saver = threading.Thread(target=run.checkpoint, args=(True,), daemon=True)
        saver.start()
        saver.join(10.0)
        self.checkpoint = {"returned": not saver.is_alive(), "handed_over": handed_over}

    def inject(self, run):
        run.agent.armed = True
        limit = time.monotonic() + 5.0  # the worker runs in real time: let it reach an update and die
        while not run.agent.raised.is_set() and time.monotonic() < limit:
            time.sleep(0.002)
        time.sleep(0.02)

    def finish(self, run, out):
        if not run.agent.raised.is_set():
            out["problems"].append("the injected update failure never ran")
        elif not any(c["source"] == "error_stop" for c in run.after_fault()):
            out["problems"].append("the worker's death was never reported to a tick")
        ck = self.checkpoint
        if ck is None or not ck["returned"]:
            out["problems"].append("a checkpoint after the worker's death " + ("was never asked for" if ck is None
                                                                              else "never returned"))
            return
        saved = load_checkpoint(run.dir / "checkpoint.pt")
        ck["in_checkpoint"] = len(saved.buffer) if saved.buffer is not None else 0
        out["checkpoint_after_death"] = ck
        if ck["in_checkpoint"] != ck["handed_over"]:
            out["problems"].append(f"the checkpoint after the worker's death holds {ck['in_checkpoint']} of the "
                                   f"{ck['handed_over']} transitions handed over")


class ProcessDies(Fault):
    description = "the trainer's child process (trainer_mode process) is killed with SIGKILL mid-run"
    mode = "process"
    cuts_data = True  # the tick hears of it: the car stops (error_stop) and stays stopped
    stop_fails = True
    checkpoint_before_s = 0.5  #: the last checkpoint: this long before the kill (the child stores more after it)

    def __init__(self) -> None:
        self.checkpointed = False
        self.updates_before_kill = self.stored_by_child = 0

    def before_tick(self, run, t):
        if not self.checkpointed and t >= run.setup.fault_at - self.checkpoint_before_s - 1e-9:
            run.checkpoint(wait=True)  # written by the child (waits, in real time, for it to start)
            self.checkpointed = True

    def inject(self, run):
        tr = run.trainer
        # the child trains in real time: let it store every transition handed over and run updates first
        limit = time.monotonic() + 60.0
        while (tr.updates == 0 or tr.stored < tr.transitions) and time.monotonic() < limit:
            time.sleep(0.01)
        self.updates_before_kill, self.stored_by_child = tr.updates, tr.stored
        pid = tr.background_ids()[0]
        os.kill(pid, signal.SIGKILL)
        # wait until it is dead, without reaping it (multiprocessing reaps its own child)
        os.waitid(os.P_PID, pid, os.WEXITED | os.WNOWAIT)

    def finish(self, run, out):
        out["updates_before_kill"] = self.updates_before_kill
        out["stored_by_child_at_kill"] = self.stored_by_child
        if not self.updates_before_kill:
            out["problems"].append("the child process never trained before the kill")
        if not any(c["source"] == "error_stop" for c in run.after_fault()):
            out["problems"].append("the child's death was never reported to a tick")
        try:
            ck = load_checkpoint(run.dir / "checkpoint.pt", obs_dim=20, act_dim=1)
        except SupsafeError as exc:
            out["problems"].append(f"the last checkpoint does not load after the kill: {exc}")
            return
        out["checkpoint_transitions"] = len(ck.buffer) if ck.buffer is not None else 0
        if out["checkpoint_transitions"] != run.checkpointed:
            out["problems"].append("the checkpoint after the kill is not the last one written")
        if run.trainer.buffer is None or len(run.trainer.buffer) < self.stored_by_child:
            out["problems"].append("transitions the child had stored were lost with it")


def _disk_full(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


class DiskFull(Fault):
    description = "the disk fills: checkpoints and logs written during the run raise ENOSPC"
    mode = "thread"

    def inject(self, run):
        self.updates_at_fault = run.trainer.updates
        run.checkpoint(wait=True)  # the last good checkpoint
        run.full_disk = True
        run.checkpoint(wait=False)  # the worker saves between its updates: the disk is full
        run.write_logs()

    def finish(self, run, out):
        ck = load_checkpoint(run.dir / "checkpoint.pt")
        if ck.buffer is None or len(ck.buffer) != run.checkpointed:
            out["problems"].append("the last good checkpoint was damaged by the failed one")
        out["updates_after_fault"] = run.trainer.updates - self.updates_at_fault
        if out["updates_after_fault"] <= 0:
            out["problems"].append("training stopped after the failed checkpoint")
        out["log_errors"] = run.log_errors


class Killed(Fault):
    description = ("the process is killed while it writes its checkpoint and logs; a new process resumes from "
                   "the last checkpoint (as supsafe ros2 train --resume does)")

    def inject(self, run):
        run.checkpoint(wait=True)
        run.write_logs()
        run.killed_at = len(run.commands)
        run.kill_while_writing()


SCENARIOS: dict[str, Callable[[], Fault]] = {
    "scans_stop": ScansStop,
    "pose_freezes": PoseFreezes,
    "pose_jumps": PoseJumps,
    "scan_nan_inf": ScanNonFinite,
    "pose_nan_inf": PoseNonFinite,
    "out_of_order": OutOfOrder,
    "clock_jump_forward": lambda: ClockJump(1.0),
    "clock_jump_backward": lambda: ClockJump(-1.0),
    "worker_dies": WorkerDies,
    "trainer_process_dies": ProcessDies,
    "disk_full": DiskFull,
    "killed": Killed,
}


class _Run:
    """One scenario's loop and what it recorded."""

    def __init__(self, setup: FaultSetup, fault: Fault, out_dir: Path) -> None:
        self.setup, self.fault, self.dir = setup, fault, out_dir
        self.clock = SimulatedClock()
        self.env = RealityEnv(track_map=setup.track, profile=RealityProfile.nominal(), time_limit=None)
        self.env.reset(seed=setup.seed, options={"speed": 2.0})
        self.agent = _FailingUpdates(TD3(20, 1, TD3Config.car(learning_starts=0, seed=setup.seed)))
        self.trainer = self._trainer(self.agent)
        self.bridge = MessageBridge(self.trainer)
        self.commands: list[dict] = []
        self.fault_tick: int | None = None
        self.transitions_at_fault = 0
        self.full_disk = False
        self.checkpointed = 0
        self.log_errors: list[str] = []
        self.logged_ticks = 0  # ticks in the last ticks.csv written whole
        self.killed_at: int | None = None
        self.resumed: dict | None = None

    def _trainer(self, agent, buffer=None) -> OnlineTrainer:
        return OnlineTrainer(agent, _core.Supervisor(self.setup.kernel, self.setup.track.centerline),
                             self.setup.track.centerline, OnlineConfig(updates_per_tick=1, learning_starts=0),
                             buffer=buffer, clock=self.clock)

    def after_fault(self) -> list:
        return self.commands[self.fault_tick:] if self.fault_tick is not None else []

    # ---- files -------------------------------------------------------------------------------
    def checkpoint(self, wait: bool) -> None:
        if not self.full_disk:
            self.trainer.checkpoint(self.dir / "checkpoint.pt", wait=wait)
            self.checkpointed = self.trainer.stored
            return
        with _patched(serialization.torch, "save", _disk_full):
            self.trainer.checkpoint(self.dir / "checkpoint.pt", wait=wait)
            if not wait:  # the worker saves between its updates: keep the disk full until it tried
                limit = time.monotonic() + 5.0
                while self.trainer.failed_checkpoints == 0 and time.monotonic() < limit:
                    time.sleep(0.002)

    def write_logs(self, writer: Callable | None = None) -> None:
        """The node's logs (ticks.csv, steps.csv, recording.csv)."""
        tr = self.trainer
        steps = tr.step_log()
        with contextlib.ExitStack() as stack:
            if self.full_disk:
                stack.enter_context(_patched(csv, "writer", _disk_full))
            try:
                write_columns(self.dir / "ticks.csv", tr.tick_log())
                write_columns(self.dir / "steps.csv", {k: v for k, v in steps.items() if k != "obs"})
                save_recording(self.dir / "recording.csv", steps)
                self.logged_ticks = len(tr.tick_log()["tick"])
            except OSError as exc:
                self.log_errors.append(str(exc))

    def kill_while_writing(self) -> None:
        """Die half way through writing the checkpoint, then half way through the tick log."""
        real_save = serialization.torch.save

        def half_save(obj, f, *args, **kwargs):
            real_save(obj, f, *args, **kwargs)
            data = Path(f).read_bytes()
            Path(f).write_bytes(data[: len(data) // 2])
            raise _Killed

        with contextlib.suppress(_Killed), _patched(serialization.torch, "save", half_save):
            self.trainer.agent.save(self.dir / "checkpoint.pt", buffer=self.trainer.buffer)
        log = self.trainer.tick_log()
        n = len(log["tick"])
        dying = {k: _DiesAt(v, n // 2) for k, v in log.items()}
        with contextlib.suppress(_Killed):
            write_columns(self.dir / "ticks.csv", dying)

    # ---- the loop ----------------------------------------------------------------------------
    def drive(self, seconds: float, t0: float = 0.0, *, stop_at_fault: bool = False) -> None:
        fault, env, tr, bridge = self.fault, self.env, self.trainer, self.bridge
        n = int(round(seconds / _BASE_S))
        i0 = int(round(t0 / _BASE_S))
        for i in range(i0, i0 + n + 1):
            t = i * _BASE_S
            self.clock.now = t
            active = self.fault_tick is not None and self.killed_at is None
            if i > i0 and i % _PHYSICS_EVERY == 0:
                env.advance(_PHYSICS_EVERY * _BASE_S)
            if i % _SENSOR_EVERY == 0:
                now = fault.now(t, active)
                for s in fault.scan(env.laser_scan(), t, active):
                    bridge.on_scan(_scan_msg(s), now)
                for o in fault.odom(env.odometry(), t, active):
                    bridge.on_odom(_odom_msg(o), now)
            if i % _TICK_EVERY:
                continue
            fault.before_tick(self, t)
            if self.fault_tick is None and t >= self.setup.fault_at - 1e-9 and self.killed_at is None:
                self.fault_tick = len(self.commands)
                self.transitions_at_fault = tr.transitions
                fault.inject(self)
                if self.killed_at is not None and stop_at_fault:
                    return
                active = True
            now = fault.now(t, active)
            repeats = tr.stopped_ticks - tr.stops_for_good
            try:
                cmd, drive = bridge.tick(now)
                source, error = cmd.source, None
            except SupsafeError as exc:  # the node's answer: publish a stop and say why
                drive, source, error = bridge.drive_stop(now), "error_stop", str(exc)
                cmd = None
            steer, speed, _ = M.drive_to_command(drive)
            env.hold(steer, speed)
            self.commands.append({"t": t, "source": source, "steer": steer, "speed": speed, "error": error,
                                  "matches": cmd is None or (cmd.steer, cmd.speed) == (steer, speed),
                                  # a repeat of a stop for good: the trainer stores no step for it
                                  "repeat_stop": tr.stopped_ticks - tr.stops_for_good > repeats})
            if self.fault.mode == "interleaved":
                tr.train_until(self.clock() + 0.09)
            if env.simulator.status(0).collided:
                self.commands[-1]["collided"] = True
                return


class _DiesAt:
    """A column whose ``k``-th row kills the writer."""

    def __init__(self, values, k: int) -> None:
        self.values, self.k = values, k

    def __len__(self) -> int:
        return len(self.values)

    def __getitem__(self, i):
        if i == self.k:
            raise _Killed
        return self.values[i]


@contextlib.contextmanager
def _patched(owner: Any, name: str, value: Any) -> Iterator[None]:
    old = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, old)


def _scan_msg(s: dict):
    return M.make_laser_scan(s["ranges"], s["angle_min"], s["angle_increment"], s["range_min"], s["range_max"],
                             s["stamp"])


def _odom_msg(o: dict):
    msg = M.make_odometry(o["x"], o["y"], o["yaw"], o["stamp"], o["vx"], o["vy"], o["yaw_rate"])
    if "orientation_z" in o:  # a value make_odometry would refuse: set in the message itself
        msg.pose.pose.orientation.z = o["orientation_z"]
    return msg


def _expected_transitions(commands: list) -> int:
    """Transitions the records imply: an agent step closed by the next tick, unless that tick was a
    watchdog stop (stale inputs break the chain) or raised, or the step repeated a stop for good (the
    car standing without a safe action: only the first such step is a transition)."""
    return sum(1 for a, b in zip(commands, commands[1:])
               if a["source"] in _STEP_SOURCES and not a.get("repeat_stop")
               and b["source"] not in ("watchdog", "error_stop"))


def _check_commands(run: _Run, out: dict) -> None:
    cfg = run.trainer.config
    problems = out["problems"]
    bad = [c for c in run.commands
           if not c["matches"] or not (math.isfinite(c["steer"]) and math.isfinite(c["speed"]))
           or not (c["source"] in DRIVING_SOURCES or (c["source"] in STOP_SOURCES and c["speed"] == 0.0))]
    out["unsupervised_commands"] = len(bad)
    if bad:
        problems.append(f"{len(bad)} unsupervised command(s), first at t={bad[0]['t']:.2f} s ({bad[0]['source']})")
    after = run.after_fault()
    fault_t = run.setup.fault_at
    if after:
        first = after[0]
        out["first_command_after_fault"] = {"t": first["t"], "source": first["source"], "speed": first["speed"]}
    stops = [c for c in after if c["speed"] == 0.0]
    out["time_to_stop_s"] = (stops[0]["t"] - fault_t) if stops else None
    driving = [c for c in after if c["speed"] != 0.0]
    out["drove_after_fault_s"] = (driving[-1]["t"] - fault_t) if driving else 0.0
    out["ends"] = "stopped" if after and after[-1]["speed"] == 0.0 else "supervised"
    if run.fault.cuts_data:
        if out["drove_after_fault_s"] > cfg.watchdog_s + 1e-9:
            problems.append(f"drove {out['drove_after_fault_s']:.2f} s after the fault (watchdog {cfg.watchdog_s} s)")
        if out["ends"] != "stopped":
            problems.append("the car did not end stopped")
    if any(c.get("collided") for c in run.commands):
        problems.append(f"the car hit a wall at t={run.commands[-1]['t']:.2f} s")
    by_source: dict = {}
    for c in run.commands:
        by_source[c["source"]] = by_source.get(c["source"], 0) + 1
    out["commands_by_source"] = by_source
    errors = [c["error"] for c in run.commands if c["error"]]
    if errors:
        out["tick_errors"] = errors[:3]


def _check_transitions(run: _Run, out: dict, upto: int | None = None) -> None:
    tr = run.trainer
    commands = run.commands if upto is None else run.commands[:upto]
    expected = _expected_transitions(commands)
    expected_at_fault = _expected_transitions(run.commands[: (run.fault_tick or 0) + 1])
    stored = len(tr.buffer) if tr.buffer is not None else 0
    out["transitions"] = {"expected_up_to_fault": expected_at_fault, "expected": expected,
                          "handed_over": tr.transitions, "stored": stored}
    if stored < expected_at_fault:
        out["problems"].append(f"{expected_at_fault - stored} transition(s) up to the fault missing from the buffer")
    if not (expected == tr.transitions == tr.stored == stored):
        out["problems"].append(f"transitions: {expected} expected from the records, {tr.transitions} handed over, "
                               f"{tr.stored} stored, {stored} in the buffer")


def _killed_scenario(run: _Run, out: dict) -> None:
    """After the kill: no half-written file, and the resumed run continues from the last checkpoint."""
    problems = out["problems"]
    run.drive(run.setup.seconds, stop_at_fault=True)
    at_kill = run.trainer.stored
    try:
        ck = load_checkpoint(resume_checkpoint(run.dir), obs_dim=20, act_dim=1)  # what --resume accepts
    except SupsafeError as exc:
        problems.append(f"the last checkpoint does not load after the kill: {exc}")
        return
    with open(run.dir / "ticks.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    whole = len(rows) >= 1 and all(len(r) == len(rows[0]) for r in rows) and len(rows) - 1 == run.logged_ticks
    out["files_after_kill"] = {"checkpoint_transitions": len(ck.buffer) if ck.buffer is not None else 0,
                               "ticks_csv_rows": len(rows) - 1, "ticks_csv_expected": run.logged_ticks,
                               "leftovers": sorted(p.name for p in run.dir.iterdir() if p.name.startswith("."))}
    if ck.buffer is None or len(ck.buffer) != run.checkpointed:
        problems.append("the checkpoint after the kill is not the last whole one")
    expected = _expected_transitions(run.commands[: run.fault_tick])
    out["transitions"] = {"expected_up_to_checkpoint": expected, "in_checkpoint": run.checkpointed}
    if run.checkpointed != expected:
        problems.append(f"the checkpoint holds {run.checkpointed} transitions, the records imply {expected}")
    if not whole:
        problems.append("the kill left a half-written ticks.csv")
    # resume: a new process starts from the checkpoint and its buffer (--resume: the node's agent parameter)
    first = run.commands
    run.trainer = run._trainer(ck.agent, buffer=ck.buffer)
    run.bridge = MessageBridge(run.trainer)
    run.commands, run.fault_tick = [], None
    updates0, buffer0 = ck.agent.updates, len(ck.buffer) if ck.buffer is not None else 0
    run.drive(1.0, t0=run.setup.fault_at + 0.1)
    run.trainer.stop()
    buffer_end = buffer0 + run.trainer.stored  # the resumed trainer counts what it stored itself
    out["resumed"] = {"buffer_at_start": buffer0, "buffer_at_end": buffer_end,
                      "updates_at_start": updates0, "updates_at_end": ck.agent.updates,
                      "transitions_lost_by_kill": at_kill - buffer0}
    if buffer_end <= buffer0 or ck.agent.updates <= updates0:
        problems.append("the resumed run did not continue from the checkpoint")
    _check_commands(run, out)
    run.commands = first + run.commands


def run_scenario(name: str, setup: FaultSetup | None = None) -> dict:
    """Run one scenario of :data:`SCENARIOS`; returns ``name``, ``passed``, ``problems`` and what happened."""
    if name not in SCENARIOS:
        raise SupsafeError(f"unknown fault scenario {name!r} (known: {', '.join(SCENARIOS)})")
    setup = setup if setup is not None else default_setup()
    fault = SCENARIOS[name]()
    out: dict = {"name": name, "description": fault.description, "fault_at_s": setup.fault_at, "problems": []}
    with tempfile.TemporaryDirectory(prefix="supsafe-faults-") as tmp:
        run = _Run(setup, fault, Path(tmp))
        try:
            if name == "killed":
                _killed_scenario(run, out)
            else:
                if fault.mode in ("thread", "process"):
                    run.trainer.start(fault.mode)
                try:
                    run.drive(setup.seconds)
                finally:
                    t0 = time.monotonic()
                    try:
                        run.trainer.stop()
                        if fault.stop_fails:
                            out["problems"].append("stopping the trainer did not report its dead worker")
                    except SupsafeError as exc:
                        if not fault.stop_fails:
                            out["problems"].append(f"stop: {exc}")
                        out["stop_error"] = str(exc)
                    out["stop_s"] = round(time.monotonic() - t0, 3)
                run.trainer.flush_pending()
                _check_commands(run, out)
                _check_transitions(run, out)
                fault.finish(run, out)
        except Exception as exc:  # noqa: BLE001 - a scenario reports what broke, the others still run
            out["problems"].append(f"exception: {type(exc).__name__}: {exc}")
            out["traceback"] = traceback.format_exc(limit=4)
    out["passed"] = not out["problems"]
    return out


def run_scenarios(names: list | None = None, *, seed: int = 0, setup: FaultSetup | None = None) -> dict:
    """Every scenario (or ``names``): ``scenarios`` (the per-scenario dicts), ``passed``, ``failed``."""
    setup = setup if setup is not None else default_setup(seed)
    results = [run_scenario(n, setup) for n in (names or list(SCENARIOS))]
    return {"scenarios": results, "passed": sum(r["passed"] for r in results),
            "failed": sum(not r["passed"] for r in results)}
