"""Online training on a car: the transport-independent loop the ROS 2 node and the real-time
simulator driver both run.

Every control tick (10 Hz) takes the latest scan observation and the latest pose, and returns the
drive command: the agent's action checked by the supervisor. The tick also closes the previous
step's transition (the supervised reformulation: reward -1 and a terminal transition when the
supervisor intervened, 0 otherwise; the car is never reset) and hands it to the trainer. Training
never runs inside a tick:

* ``schedule="paper"`` — Evans et al.'s car schedule: after every ``paper_steps`` (20) driving
  steps the car is commanded to stop, ``paper_updates`` (20) TD3 updates run, and driving resumes
  once both the updates are done and the car stands still.
* ``schedule="continuous"`` — the car never stops: each driving tick grants ``updates_per_tick``
  updates, run *between* ticks, either by a background thread (:meth:`OnlineTrainer.start`;
  torch releases the GIL inside its kernels, and the thread gives the GIL back every
  ``worker_switch_interval_s``) or time-sliced by the caller's loop (:meth:`OnlineTrainer.train_until`,
  which stops before the next tick's deadline).

Safety of the tick itself:

* **watchdog** — when the latest scan or pose is older than ``watchdog_s`` (0.2 s: the F1Tenth
  ackermann mux drops a silent driver after 0.2 s), or missing, the command is a stop (speed 0) and
  no transition is stored;
* **deadline** — a tick measures its own latency; when the agent's forward pass would end past
  ``deadline_s`` after the tick started (or did), the agent's action is dropped and the supervisor's
  safe action is sent instead (pure pursuit on the centerline, checked by the supervisor like any
  action), and the tick counts as a missed deadline;
* the pose can be late and noisy (a particle filter): :class:`StateEstimator` rebuilds the 7-D
  state the supervisor needs — steering from the commands sent, speed from the odometry twist or
  pose differences — and predicts it forward to the tick's time with the vehicle model.

The configuration is :mod:`supsafe.online.config`'s, the state estimator
:mod:`supsafe.online.estimator`'s, the process mode :mod:`supsafe.online.process_backend`'s, the car
factories :mod:`supsafe.online.car`'s.

Only the worker (or :meth:`train_until`) touches the replay buffer; ticks append transitions to a
queue the trainer drains before every update, so no transition is lost whatever the timing.
Time is injected: ``clock`` (latency and deadlines) and the ``now`` of each tick (the time base of
the message stamps), so the tests run on simulated clocks.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time
from typing import Callable

import numpy as np

from .. import _core
from ..errors import SupsafeError
from ..safety.safe_start import stopped_for_good
from ..safety.supervised_action import normalised_steer, supervise_action
from .config import COMMAND_SOURCES, SCHEDULES, Command, OnlineConfig
from .estimator import StateEstimator
from .gc_clock import gc_clock
from .process_backend import ProcessBackend
from .ring import Ring

__all__ = [
    "SCHEDULES",
    "COMMAND_SOURCES",
    "OnlineConfig",
    "Command",
    "StateEstimator",
    "OnlineTrainer",
]


#: A supervised action's status -> the command's source.
_SOURCE_OF_STATUS = {"safe": "agent", "intervened": "intervened", "no_safe_action": "no_safe_action",
                     "invalid_input": "invalid_input"}


class OnlineTrainer:
    """The online loop. ``agent``: a :class:`~supsafe.rl.td3.TD3` (acts in [-1, 1]); ``supervisor``: a
    :class:`supsafe._core.Supervisor` (or None in drive mode: the agent's action goes out
    unchecked); ``centerline``: the track's centerline (the safe action's pure pursuit).

    Feed it with :meth:`observe_scan` (the observation vector and its stamp) and
    :meth:`observe_pose` (or :meth:`observe_state` for a full state), call :meth:`tick` every
    period, and train either with :meth:`start` / :meth:`stop` (background thread) or by calling
    :meth:`train_until` between ticks. :meth:`summary`, :meth:`tick_log` and :meth:`step_log` report.
    """

    def __init__(self, agent, supervisor, centerline, config: OnlineConfig | None = None, *, buffer=None,
                 estimator: StateEstimator | None = None, clock: Callable[[], float] = time.perf_counter,
                 pure_pursuit_params=None) -> None:
        self.config = cfg = (config or OnlineConfig()).validate()
        if agent is None:
            raise SupsafeError("OnlineTrainer needs an agent")
        if supervisor is None and cfg.train:
            raise SupsafeError("training online needs a supervisor (the car must never leave the kernel)")
        if centerline is None:
            raise SupsafeError("OnlineTrainer needs the track's centerline (the safe action's pure pursuit)")
        self.agent = agent
        self.supervisor = supervisor
        self.buffer = buffer if buffer is not None else (agent.make_buffer() if cfg.train else None)
        self.estimator = estimator if estimator is not None else StateEstimator(predict=False)
        self.clock = clock
        pp = pure_pursuit_params if pure_pursuit_params is not None else (
            supervisor.params.pure_pursuit if supervisor is not None else _core.PurePursuitParams())
        self._pp = _core.PurePursuit(centerline, pp)
        self._learning_starts = (cfg.learning_starts if cfg.learning_starts is not None
                                 else int(agent.config.learning_starts))
        self._obs_dim = int(agent.obs_dim)

        # latest inputs
        self._obs: np.ndarray | None = None
        self._scan_stamp = -math.inf
        # the transition waiting for its next observation: (obs, action, reward, terminated)
        self._pending: tuple | None = None
        self._queue: collections.deque = collections.deque()
        # training state
        self._lock = threading.Lock()          # credits and counters shared with the worker
        self._update_lock = threading.Lock()   # one update (or checkpoint) at a time
        self._credits = 0
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._old_switch: float | None = None
        self._worker_error: BaseException | None = None
        self._checkpoint_request: tuple | None = None
        self.failed_checkpoints = 0     # checkpoints that raised OSError (a full disk): training went on
        self.last_checkpoint_error: str | None = None
        # paper schedule
        self._since_pause = 0
        self._pausing = False
        # counters
        self.ticks = 0
        self.steps = 0              # driving steps the agent acted in (training or not)
        self.transitions = 0        # transitions handed to the trainer
        self._stored = 0            # transitions added to the buffer
        self._updates = 0
        self._dropped = 0           # updates granted but dropped (backlog cap, or not ready to learn)
        self.lost_transitions = 0   # process mode: the ring was full (the trainer process stalled)
        self._backend: ProcessBackend | None = None
        self.interventions = 0
        self.no_safe_action = 0
        # A car the supervisor stopped with no safe action, standing, over a constant-speed kernel: it
        # cannot move off by itself (no slow mode), so an operator must move it (stop_message()).
        self.stopped_for_good = False
        self.stops_for_good = 0      # times the car came to be stopped for good
        self.stopped_ticks = 0       # ticks it stood so (their transitions are not stored but the first)
        self._speed_modes = bool(getattr(supervisor, "speed_modes", False))
        self._told_stopped = False   # what operator_notice() last said
        self.missed_deadlines = 0
        self.watchdog_stops = 0
        self.training_stops = 0     # paper schedule: stops to train
        self.episodes = 0
        self.last_losses: dict = {}
        self._act_est = 2e-4        # typical agent forward pass [s]
        self._act_times: collections.deque = collections.deque(maxlen=31)
        self._update_est = 1e-3     # typical update [s]
        self._update_times: collections.deque = collections.deque(maxlen=63)
        # bounded per-tick / per-step records (see TICK_COLUMNS, STEP_COLUMNS)
        self._tick_ring = Ring(cfg.log_capacity, len(self.TICK_COLUMNS))
        self._step_ring = Ring(cfg.log_capacity, len(self.STEP_COLUMNS), self._obs_dim)
        self._gc = gc_clock()
        self._cpu0 = 0.0
        self._entry = 0.0
        self._gc0 = 0.0
        self._latency_max = 0.0
        self.late_ticks = 0              # command left after deadline_s
        self.late_ticks_cpu_ok = 0       # ... while the tick's own CPU time stayed within deadline_s
        self.missed_late_start = 0       # missed deadlines whose tick began too late to ask the agent
        #: The latest tick's driving step for a recorder (supsafe.logs.online_recorder): (obs, state,
        #: pending_before, agent_steer, SupervisedAction or None); None when the tick did not drive.
        self.last_step: tuple | None = None

    # ---- inputs ----------------------------------------------------------------------------
    def observe_scan(self, obs, stamp: float) -> None:
        """The latest observation (``agent.obs_dim`` values, already scaled) taken at ``stamp``.
        A wrong shape or non-finite values raise and change nothing."""
        o = np.asarray(obs, dtype=np.float32).reshape(-1)
        if o.shape != (self._obs_dim,):
            raise SupsafeError(f"observation must have {self._obs_dim} values, got shape {np.shape(obs)}")
        if not np.isfinite(o).all() or not math.isfinite(float(stamp)):
            raise SupsafeError("observation and its stamp must be finite")
        self._obs = o.copy()
        self._scan_stamp = float(stamp)

    def observe_pose(self, x, y, yaw, stamp, speed=None, yaw_rate=None, slip=None) -> None:
        """The latest pose (and optional twist) taken at ``stamp``; see :class:`StateEstimator`. A pose
        that repeats the last one exactly, stamped later while the car moves, is a localisation that
        froze: it raises and changes nothing (the watchdog then stops the car)."""
        if self.estimator.repeats_while_moving(x, y, yaw, stamp):
            raise SupsafeError(f"the pose repeats exactly while the car moves (stamp {stamp}): the localisation froze")
        self.estimator.observe(x, y, yaw, stamp, speed=speed, yaw_rate=yaw_rate, slip=slip)

    def observe_state(self, state, stamp) -> None:
        """A full 7-D state measured at ``stamp`` (a simulator's true state, or a state estimator's)."""
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if s.shape != (7,):
            raise SupsafeError(
                f"state must have 7 values [x, y, steer, speed, yaw, yaw_rate, slip], got {np.shape(state)}")
        self.estimator.observe(s[0], s[1], s[4], stamp, speed=s[3], yaw_rate=s[5], slip=s[6], steer=s[2])

    # ---- the tick --------------------------------------------------------------------------
    def tick(self, now: float | None = None, started: float | None = None) -> Command:
        """One control period: the command to send now. ``now``: the time base of the stamps
        (default: ``clock()``); ``started``: when the tick began on ``clock`` (default: now on
        ``clock``; a scheduler passes the tick's scheduled time so that waking up late counts)."""
        entry = self.clock()
        c0 = entry if started is None else float(started)
        self._entry = entry
        self._cpu0 = time.thread_time()  # the tick's own CPU time: its cost without preemption
        self._gc0 = self._gc.seconds
        if now is None:
            now = self.clock()
        cfg = self.config
        k = self.ticks
        self.ticks += 1
        self.last_step = None
        try:
            self._raise_worker_error()
        except SupsafeError:
            self._pending = None  # the caller sends a stop: the pending step gets no next observation
            raise

        # --- watchdog: stale or missing inputs stop the car, and break the transition chain
        scan_age = now - self._scan_stamp
        pose_age = now - self.estimator.stamp
        if (self._obs is None or not self.estimator.has_measurement or abs(scan_age) > cfg.watchdog_s
                or abs(pose_age) > cfg.watchdog_s):
            self._pending = None
            self.watchdog_stops += 1
            cmd = Command(self.estimator.steer_command_at(now), 0.0, "watchdog", tick=k)
            return self._finish(cmd, c0, now, None)

        state = self.estimator.state_at(now)
        obs = self._obs

        # --- close the previous step's transition with this observation
        if self._pending is not None:
            o, a, r, term = self._pending
            self._pending = None
            if cfg.train:
                if self._backend is not None:
                    if self._backend.push(o, a, r, obs, term):
                        self.transitions += 1
                    else:
                        self.lost_transitions += 1
                else:
                    self._queue.append((o, a, r, obs, term))
                    self.transitions += 1

        # --- paper schedule: stop every paper_steps steps until the updates ran and the car stands
        if cfg.schedule == "paper" and cfg.train:
            if not self._pausing and self._since_pause >= cfg.paper_steps:
                self._pausing = True
                self.training_stops += 1
                self.episodes += 1  # the car stops: the learner's episode ends (truncated, it bootstraps)
                self._grant(cfg.paper_updates, cap=False)
            if self._pausing:
                busy = self.pending_updates() > 0
                if busy or abs(state[3]) > cfg.stop_speed:
                    steer = self._pp.steer(state[0], state[1], state[4])
                    return self._finish(Command(steer, 0.0, "training_stop", tick=k), c0, now, state)
                self._pausing = False
                self._since_pause = 0

        # --- the agent, unless it would be late
        action = None
        a_started = None
        if self.clock() - c0 + 2.0 * self._act_est <= cfg.deadline_s:
            a0 = a_started = self.clock()
            if cfg.train and self.steps < self._learning_starts:
                action = self.agent.random_action()
            else:
                explore = cfg.train and cfg.explore
                action = (self._backend.actor.act(obs, explore) if self._backend is not None
                          else self.agent.act(obs, explore=explore))
            a1 = self.clock()
            self._act_times.append(a1 - a0)
            # The median of recent forward passes: one preempted pass must not make every later
            # tick give up on the agent.
            self._act_est = float(np.median(self._act_times))
            if a1 - c0 > cfg.deadline_s:
                action = None  # too late: the safe action goes out, and the agent learns nothing from it
        if action is None:
            self.missed_deadlines += 1
            self.missed_late_start += a_started is None  # too late before the agent was even asked
            steer = self._pp.steer(state[0], state[1], state[4])
            if self.supervisor is not None:
                d = self.supervisor.supervise(state, steer, cfg.speed)
                steer, speed = d.steer, d.speed
                self._note_stop("no_safe_action" if d.status == _core.SupervisorStatus.NO_SAFE_ACTION else "", state)
            else:
                speed = cfg.speed
            self._since_pause += 1  # the paper schedule's stop rhythm counts driving periods
            return self._finish(Command(steer, speed, "deadline", tick=k), c0, now, state)

        sa = None
        if self.supervisor is None:  # drive mode without a supervisor: the agent's action goes out
            a_norm = normalised_steer(action)
            agent_steer = a_norm * cfg.max_steer
            source, steer, speed = "agent", agent_steer, cfg.speed
            pending_before = math.nan
        else:
            pending_before = self.supervisor.pending_steer
            sa = supervise_action(self.supervisor, state, action, max_steer=cfg.max_steer)  # steers only
            a_norm, steer, speed = sa.agent_steer, sa.steer, sa.speed
            agent_steer = a_norm * cfg.max_steer
            source = _SOURCE_OF_STATUS[sa.status]
        # a car standing without a safe action: its first such step is a transition like any other,
        # the repeats (the same observation, until someone moves the car) are not
        repeat = self._note_stop(sa.status if sa is not None else "", state)
        intervened = source != "agent"
        self.interventions += intervened
        self.no_safe_action += source == "no_safe_action"
        self.steps += 1
        self._since_pause += 1
        reward = -1.0 if intervened else 0.0
        if cfg.train and not repeat:
            self._pending = (obs, np.array([a_norm], dtype=np.float32), reward, intervened)
            if intervened:
                self.episodes += 1
            if cfg.schedule == "continuous":
                self._grant(cfg.updates_per_tick, cap=True)
        cmd = Command(steer, speed, source, agent_steer=agent_steer, tick=k)
        self.last_step = (obs, state, pending_before, agent_steer, sa)
        ring = self._step_ring
        i = ring.next_index()
        row = ring.rows[i]
        row[:8] = (k, now, agent_steer, steer, speed, intervened, reward, pending_before)
        row[8:] = state
        if ring.obs is not None:  # always: the step ring is made with the agent's obs_dim
            ring.obs[i] = obs
        return self._finish(cmd, c0, now, state)

    def _note_stop(self, status: str, state) -> bool:
        """Update :attr:`stopped_for_good` from a supervised tick's status (a name of
        :data:`~supsafe.safety.supervised_action.STATUS_NAMES`) and state; True when the car was
        already stopped for good at the tick before and still is."""
        was = self.stopped_for_good
        now = self.supervisor is not None and stopped_for_good(status, self._speed_modes, float(state[3]),
                                                                standstill=self.config.stop_speed)
        self.stopped_for_good = now
        self.stops_for_good += now and not was
        self.stopped_ticks += now
        return was and now

    def stop_message(self) -> str:
        """What an operator must be told while :attr:`stopped_for_good` (empty otherwise)."""
        if not self.stopped_for_good:
            return ""
        return ("the car stands where the supervisor has no safe action, and its constant-speed kernel has no mode "
                f"to move off with: move the car back onto the track (stop {self.stops_for_good}; it drives on by "
                "itself once the supervisor has a safe action there)")

    def operator_notice(self) -> str:
        """A line for the operator when the car has come to be stopped for good since the last call
        (:meth:`stop_message`), or drives again after such a stop; empty otherwise. The ROS 2 node logs
        it after every tick, so the car standing at the side of the track is said once, not every tick."""
        if self.stopped_for_good == self._told_stopped:
            return ""
        self._told_stopped = self.stopped_for_good
        if self.stopped_for_good:
            return self.stop_message()
        return f"the car drives again after stop {self.stops_for_good}"

    def _finish(self, cmd: Command, c0: float, now: float, state) -> Command:
        self.estimator.command(now, cmd.steer, cmd.speed)
        end = self.clock()
        cpu = time.thread_time() - self._cpu0
        cmd.latency_s = lat = end - c0
        ring = self._tick_ring
        ring.rows[ring.next_index()] = (cmd.tick, now, lat, COMMAND_SOURCES.index(cmd.source), cmd.steer, cmd.speed,
                                        self.updates, cpu, self._entry - c0, end - self._entry,
                                        self._gc.seconds - self._gc0)
        if lat > self._latency_max:
            self._latency_max = lat
        if lat > self.config.deadline_s:
            self.late_ticks += 1
            self.late_ticks_cpu_ok += cpu <= self.config.deadline_s
        return cmd

    def flush_pending(self) -> None:
        """Drop the transition still waiting for its next observation (the loop is ending)."""
        self._pending = None

    # ---- training --------------------------------------------------------------------------
    def _grant(self, n: int, cap: bool) -> None:
        if n <= 0:
            return
        if self._backend is not None:
            self._backend.grant(n, cap)
            return
        with self._lock:
            self._credits += n
            if cap:
                limit = self.config.max_backlog_ticks * self.config.updates_per_tick
                if self._credits > limit:
                    self._dropped += self._credits - limit
                    self._credits = limit
        self._wake.set()

    def _drain(self) -> None:
        q, buffer = self._queue, self.buffer
        if buffer is None:  # not training (config.train off): nothing is ever queued
            return
        while q:
            o, a, r, o2, term = q.popleft()
            buffer.add(o, a, r, o2, term)
            self._stored += 1

    def _ready(self) -> bool:
        buffer = self.buffer
        return buffer is not None and len(buffer) > 0 and self._stored >= max(self._learning_starts, 1)

    def _update_once(self) -> bool:
        """Drain the queue and run one update if one is granted; False when there was none to run."""
        with self._lock:
            if self._credits <= 0:
                return False
        with self._update_lock:
            self._drain()
            if not self._ready():
                with self._lock:
                    self._dropped += self._credits
                    self._credits = 0
                return False
            u0 = self.clock()
            self.last_losses = self.agent.update(self.buffer, 1)
            self._update_times.append(self.clock() - u0)
            self._update_est = float(np.median(self._update_times))
        with self._lock:
            self._credits -= 1
            self._updates += 1
        return True

    def pending_updates(self) -> int:
        if self._backend is not None:
            return self._backend.pending()
        with self._lock:
            return self._credits

    @property
    def updates(self) -> int:
        """TD3 updates run so far."""
        return self._backend.updates if self._backend is not None else self._updates

    @property
    def stored(self) -> int:
        """Transitions added to the replay buffer so far."""
        return self._backend.stored if self._backend is not None else self._stored

    @property
    def dropped_updates(self) -> int:
        """Updates granted but not run (backlog cap, or not ready to learn yet)."""
        return self._backend.dropped_total if self._backend is not None else self._dropped

    def train_until(self, t_end: float) -> int:
        """Time-sliced training in the caller's thread: run granted updates while one more still
        ends ``update_margin_s`` before ``t_end`` (on ``clock``); returns how many ran."""
        if not self.config.train:
            return 0
        self._raise_worker_error()
        n = 0
        margin = self.config.update_margin_s
        while self.clock() + self._update_est + margin < t_end:
            if not self._update_once():
                break
            n += 1
        if self._checkpoint_request is not None and self.clock() + 0.05 < t_end:
            self._do_checkpoint()
        return n

    def start(self, mode: str = "thread") -> None:
        """Train in the background until :meth:`stop`: ``"thread"`` — a worker thread of this
        process (torch releases the GIL inside its kernels; the GIL switch interval is lowered while
        it runs); ``"process"`` — a child process (the control loop never waits for the GIL; the
        actor reaches it through shared memory)."""
        if mode not in ("thread", "process"):
            raise SupsafeError(f"mode must be thread or process, got {mode!r}")
        if not self.config.train or self.running:
            return
        if mode == "process":
            with self._update_lock:
                self._drain()  # the child starts from the buffer as it is now
            self._backend = ProcessBackend(self.agent, self.buffer, learning_starts=self._learning_starts,
                                           backlog_limit=self.config.max_backlog_ticks * self.config.updates_per_tick)
            self._backend_base = (self._updates, self._stored, self._dropped)
            return
        self._stopping = False
        if self.config.worker_switch_interval_s is not None:
            self._old_switch = sys.getswitchinterval()
            sys.setswitchinterval(self.config.worker_switch_interval_s)
        self._thread = threading.Thread(target=self._worker, name="supsafe-online-trainer", daemon=True)
        self._thread.start()

    def stop(self, drain: bool = True) -> None:
        """Stop the background training (after the update it is running) and store every queued
        transition (process mode: the child's agent and buffer replace this process's)."""
        if self._backend is not None:
            b, self._backend = self._backend, None
            u0, s0, d0 = self._backend_base
            stopped = False
            try:
                self.last_losses = b.stop(self.agent, self.buffer)
                stopped = True
            finally:
                # a dead child's buffer is gone; this process's copy holds every transition pushed
                stored = b.stored if stopped else b.mirrored
                self._updates, self._stored, self._dropped = u0 + b.updates, s0 + stored, d0 + b.dropped_total
        if self._thread is not None:
            self._stopping = True
            self._wake.set()
            self._thread.join()
            self._thread = None
            if self._old_switch is not None:
                sys.setswitchinterval(self._old_switch)
                self._old_switch = None
        if drain and self.buffer is not None:
            with self._update_lock:
                self._drain()
        self._raise_worker_error()

    @property
    def running(self) -> bool:
        return self._thread is not None or self._backend is not None

    def background_ids(self) -> list:
        """What trains in the background, for the operating system: the worker thread's native id
        (thread mode) or the child's pid (process mode); empty when nothing does."""
        if self._thread is not None and self._thread.native_id is not None:
            return [int(self._thread.native_id)]
        if self._backend is not None:
            return [int(self._backend.pid)]
        return []

    def last_tick_record(self) -> np.ndarray:
        """The latest tick's record (columns :attr:`TICK_COLUMNS`): a view, rewritten by the next
        tick. Raises before the first tick."""
        ring = self._tick_ring
        if ring.count == 0:
            raise SupsafeError("no tick yet")
        return ring.rows[(ring.count - 1) % ring.capacity]

    def _worker(self) -> None:
        try:
            while not self._stopping:
                self._wake.wait(0.05)
                self._wake.clear()
                while not self._stopping and self._update_once():
                    pass
                if self._checkpoint_request is not None:
                    self._do_checkpoint()
                if not self._stopping:
                    with self._update_lock:
                        self._drain()
        except BaseException as exc:  # noqa: BLE001 - surfaced by the next tick / stop()
            self._worker_error = exc

    def _raise_worker_error(self) -> None:
        if self._backend is not None and not self._backend.alive():
            raise SupsafeError(f"the online trainer's process died ({self._backend.death()})")
        if self._worker_error is not None:
            exc, self._worker_error = self._worker_error, None
            raise SupsafeError(f"the online trainer's worker failed: {type(exc).__name__}: {exc}") from exc

    # ---- checkpoints -----------------------------------------------------------------------
    def checkpoint(self, path, extra: dict | None = None, wait: bool = True) -> None:
        """Save the agent and replay buffer (:meth:`supsafe.rl.td3.TD3.save`). With a
        worker running the save happens between its updates; ``wait`` blocks until it is written
        (never call that from a tick). Without a worker, or when it died, it is written now."""
        if self._backend is not None:
            self._backend.checkpoint(path, {"online": self.summary(), "config": self.config.to_dict(), **(extra or {})},
                                     wait)
            return
        thread = self._thread
        if thread is None or not thread.is_alive():
            self._checkpoint_request = (path, extra, None)
            self._do_checkpoint()
            return
        done = threading.Event()
        failed = self.failed_checkpoints
        self._checkpoint_request = (path, extra, done)
        self._wake.set()
        if wait:
            while not done.wait(0.05) and thread.is_alive():
                pass
            if not done.is_set():  # the worker died before it saved (it would never answer): save here
                req = self._checkpoint_request
                if req is not None and req[2] is done:
                    self._checkpoint_request = (path, extra, None)
                self._do_checkpoint()
                return
            self._raise_worker_error()
            if self.failed_checkpoints > failed:
                raise SupsafeError(f"checkpoint failed: {self.last_checkpoint_error}")

    def _do_checkpoint(self) -> None:
        req, self._checkpoint_request = self._checkpoint_request, None
        if req is None:
            return
        path, extra, done = req
        try:
            with self._update_lock:
                self._drain()
                self.agent.save(path, buffer=self.buffer,
                                extra={"online": self.summary(), "config": self.config.to_dict(), **(extra or {})})
        except OSError as exc:  # a full disk fails this checkpoint (the last one stays whole), not the worker
            self.failed_checkpoints += 1
            self.last_checkpoint_error = f"{path}: {exc}"
            if done is None:  # the caller saves in its own thread: it hears of it now
                raise
        finally:
            if done is not None:
                done.set()

    # ---- reports ---------------------------------------------------------------------------
    #: Columns of :meth:`tick_log`: ``latency_s`` runs from the tick's start (``started``) to its
    #: command, ``start_delay_s`` from ``started`` to when the tick's code began (a late wake-up, the
    #: caller's work), ``work_s`` from then to the command (wall), ``cpu_s`` the tick thread's CPU
    #: time over ``work_s``, ``gc_s`` the garbage collector's time within ``work_s`` (any thread).
    TICK_COLUMNS = ("tick", "time", "latency_s", "source", "steer", "speed", "updates", "cpu_s", "start_delay_s",
                    "work_s", "gc_s")

    def summary(self) -> dict:
        """Counters over the whole run; the latency percentiles over the ticks still kept
        (``ticks_in_stats``: all of them unless the run outgrew ``log_capacity``)."""
        ring = self._tick_ring
        n = len(ring)
        C = self.TICK_COLUMNS.index

        def pct(k: int, q: float, scale: float = 1e3):
            return float(np.percentile(ring.column(k), q)) * scale if n else None

        if n:
            src = ring.column(C("source"))
            driving_sources = [COMMAND_SOURCES.index(s) for s in ("agent", "intervened", "no_safe_action")]
            driving = int(np.isin(src, driving_sources).sum())
            gc_s = ring.column(C("gc_s"))
        else:
            driving, gc_s = 0, np.zeros(0)
        if ring.count > n:  # older ticks were dropped from the records: rate from the kept ones
            kept_updates = ring.column(C("updates"))
            upt = (float(kept_updates.max() - kept_updates.min()) / driving) if driving else 0.0
        else:
            upt = self.updates / driving if driving else 0.0
        return {
            "schedule": self.config.schedule,
            "ticks": self.ticks,
            "steps": self.steps,
            "transitions": self.transitions,
            "stored": self.stored,
            "updates": self.updates,
            "updates_per_driving_tick": upt,
            "dropped_updates": self.dropped_updates,
            "lost_transitions": self.lost_transitions,
            "interventions": self.interventions,
            "no_safe_action": self.no_safe_action,
            "stops_for_good": self.stops_for_good,
            "stopped_ticks": self.stopped_ticks,
            "missed_deadlines": self.missed_deadlines,
            "missed_deadlines_late_start": self.missed_late_start,
            "late_ticks": self.late_ticks,
            "late_ticks_cpu_within_deadline": self.late_ticks_cpu_ok,
            "watchdog_stops": self.watchdog_stops,
            "failed_checkpoints": self.failed_checkpoints,
            "training_stops": self.training_stops,
            "episodes": self.episodes,
            "ticks_in_stats": n,
            "tick_p50_ms": pct(C("latency_s"), 50),
            "tick_p99_ms": pct(C("latency_s"), 99),
            "tick_max_ms": self._latency_max * 1e3 if n else None,
            "tick_cpu_p50_ms": pct(C("cpu_s"), 50),
            "tick_cpu_p99_ms": pct(C("cpu_s"), 99),
            "tick_start_delay_p99_ms": pct(C("start_delay_s"), 99),
            "tick_work_p50_ms": pct(C("work_s"), 50),
            "tick_work_p99_ms": pct(C("work_s"), 99),
            "ticks_with_gc": int((gc_s > 0).sum()),
            "tick_gc_max_ms": float(gc_s.max()) * 1e3 if n else None,
        }

    def tick_log(self) -> dict:
        """The kept ticks (the latest ``log_capacity``), oldest first: the columns of
        :attr:`TICK_COLUMNS` (``source`` as names)."""
        rows = self._tick_ring.ordered()
        out = {}
        for k, name in enumerate(self.TICK_COLUMNS):
            col = rows[:, k]
            if name == "source":
                out[name] = np.array([COMMAND_SOURCES[int(i)] for i in col], dtype=str)
            elif name in ("tick", "updates"):
                out[name] = col.astype(np.int64)
            else:
                out[name] = col
        return out

    STEP_COLUMNS = ("tick", "time", "agent_steer", "applied_steer", "applied_speed", "intervened", "reward",
                    "pending_steer", "x", "y", "steer", "speed", "yaw", "yaw_rate", "slip")

    def step_log(self) -> dict:
        """The kept driving steps (the agent acted; the latest ``log_capacity``), oldest first: the
        columns of :attr:`STEP_COLUMNS` — the state is the estimate the supervisor saw,
        ``pending_steer`` the supervisor's FIFO assumption before its check (NaN without a
        supervisor) — and ``obs`` ([steps, obs_dim], the agent's input)."""
        rows = self._step_ring.ordered()
        out = {}
        for k, name in enumerate(self.STEP_COLUMNS):
            col = rows[:, k]
            out[name] = col.astype(np.int64) if name in ("tick", "intervened") else col
        out["obs"] = self._step_ring.ordered_obs()
        return out
