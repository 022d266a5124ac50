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

Only the worker (or :meth:`train_until`) touches the replay buffer; ticks append transitions to a
queue the trainer drains before every update, so no transition is lost whatever the timing.
Time is injected: ``clock`` (latency and deadlines) and the ``now`` of each tick (the time base of
the message stamps), so the tests run on simulated clocks.
"""

from __future__ import annotations

import collections
import gc
import math
import sys
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable, Optional

import numpy as np

from ..errors import SupsafeError

__all__ = [
    "SCHEDULES",
    "COMMAND_SOURCES",
    "OnlineConfig",
    "Command",
    "StateEstimator",
    "OnlineTrainer",
]

SCHEDULES = ("paper", "continuous")

#: Where a tick's command came from.
COMMAND_SOURCES = (
    "agent",           # the agent's action passed the supervisor's check
    "intervened",      # the supervisor replaced the agent's action
    "no_safe_action",  # nothing passed: the supervisor's stop
    "deadline",        # the agent was too late: the supervisor's safe action
    "watchdog",        # stale or missing scan/pose: stop
    "training_stop",   # paper schedule: stopped to train
)


def _pos(name: str, value: Any, integer: bool = False, allow_zero: bool = False) -> None:
    ok_type = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float, np.floating, np.integer))
    if isinstance(value, bool) or not ok_type or not math.isfinite(float(value)) or (
        value < 0 if allow_zero else value <= 0
    ):
        what = "integer" if integer else "number"
        raise SupsafeError(f"OnlineConfig.{name} must be a {'non-negative' if allow_zero else 'positive'} {what}, "
                           f"got {value!r}")


@dataclass(frozen=True)
class OnlineConfig:
    """How the online loop drives and trains. Times in seconds."""

    schedule: str = "continuous"
    """``"continuous"`` (train between ticks, never stop) or ``"paper"`` (stop every
    ``paper_steps`` steps to run ``paper_updates`` updates)."""
    period_s: float = 0.1
    """Control period (10 Hz)."""
    deadline_s: float = 0.02
    """Latency budget of a tick, from its start to the command: past it the supervisor's safe
    action is sent instead of the agent's."""
    watchdog_s: float = 0.2
    """Scan or pose older than this stops the car."""
    speed: float = 2.0
    """Commanded speed [m/s] (the supervisor's kernel speed)."""
    max_steer: float = 0.4
    """Normalised action 1 = this steering [rad]."""
    updates_per_tick: int = 20
    """Continuous schedule: TD3 updates granted per driving tick."""
    max_backlog_ticks: int = 2
    """Continuous schedule: granted updates not run after this many ticks' worth are dropped (the
    trainer never falls further behind the car than that)."""
    paper_steps: int = 20
    """Paper schedule: driving steps between stops."""
    paper_updates: int = 20
    """Paper schedule: updates run at each stop."""
    stop_speed: float = 0.05
    """Paper schedule: the car counts as stopped below this speed [m/s]."""
    train: bool = True
    """False: drive only (no transitions, no updates, no exploration)."""
    explore: bool = True
    """Add the agent's exploration noise while training."""
    learning_starts: Optional[int] = None
    """Steps with uniformly random actions before the policy acts (None: the agent's
    ``TD3Config.learning_starts``)."""
    update_margin_s: float = 0.003
    """:meth:`OnlineTrainer.train_until` stops this long before its end time."""
    worker_switch_interval_s: Optional[float] = 0.0005
    """While the background worker runs, ``sys.setswitchinterval`` is set to this (None: leave
    it): how long the worker may hold the GIL when a tick wants it."""
    log_capacity: int = 65536
    """Per-tick and per-step records kept in memory (the latest ones: 65536 ticks are 1.8 h at
    10 Hz). They live in preallocated arrays, so a long run neither grows its memory nor gives the
    garbage collector more objects to scan; counters cover the whole run."""

    def validate(self) -> "OnlineConfig":
        if self.schedule not in SCHEDULES:
            raise SupsafeError(f"unknown schedule {self.schedule!r} (expected one of: {', '.join(SCHEDULES)})")
        for name in ("period_s", "deadline_s", "watchdog_s", "max_steer", "stop_speed", "update_margin_s"):
            _pos(name, getattr(self, name))
        _pos("speed", self.speed, allow_zero=True)
        for name in ("updates_per_tick", "max_backlog_ticks", "paper_steps", "paper_updates", "log_capacity"):
            _pos(name, getattr(self, name), integer=True, allow_zero=name == "updates_per_tick")
        if self.learning_starts is not None:
            _pos("learning_starts", self.learning_starts, integer=True, allow_zero=True)
        if self.worker_switch_interval_s is not None:
            _pos("worker_switch_interval_s", self.worker_switch_interval_s)
        if self.deadline_s >= self.period_s:
            raise SupsafeError(f"OnlineConfig.deadline_s ({self.deadline_s}) must be shorter than period_s ({self.period_s})")
        return self

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Command:
    """What a tick sends to the car."""

    steer: float            #: [rad]
    speed: float            #: [m/s]
    source: str             #: one of :data:`COMMAND_SOURCES`
    agent_steer: float = math.nan  #: the agent's steering when it acted [rad]
    latency_s: float = 0.0  #: from the tick's start to this command
    tick: int = 0           #: tick index

    @property
    def stop(self) -> bool:
        return self.speed == 0.0


# ---------------------------------------------------------------------------------------------
# state estimation


class StateEstimator:
    """The supervisor's 7-D state [x, y, δ, v, ψ, r, β] at a tick's time from the latest pose.

    A pose measurement brings (x, y, ψ) at its stamp, optionally the speed, yaw rate and slip (an
    odometry twist); the steering angle is not measured on an F1Tenth car, so it is the actuator
    model's response to the commands this loop sent (FIFO delay, rate limit ``sv_max``). A missing
    speed is estimated from consecutive poses. With ``predict`` the state is rolled forward from the
    stamp to the tick's time through the vehicle model under the commands in effect meanwhile —
    a particle filter's pose is tens of milliseconds old.
    """

    def __init__(self, params=None, *, dt: float = 0.01, steer_delay_steps: int = 2, predict: bool = True,
                 history_s: float = 2.0) -> None:
        from .. import _core

        self.params = params if params is not None else _core.VehicleParams()
        self.dt = float(dt)
        self.delay = int(steer_delay_steps) * self.dt
        self.predict = bool(predict)
        self.history_s = float(history_s)
        self._vehicle = _core.Vehicle(self.params, _core.Integrator.RK4, self.dt, int(steer_delay_steps))
        self._steer_delay_steps = int(steer_delay_steps)
        # (time, steer command, speed command), oldest first; the first entry's steer is taken as
        # the steering angle at its time (the integration's initial condition).
        self._commands: collections.deque = collections.deque()
        self._meas: Optional[np.ndarray] = None  # state at the stamp
        self._stamp = -math.inf
        self._prev_pose: Optional[tuple] = None   # (stamp, x, y) for speed from pose differences
        self._speed_estimate = 0.0

    # ---- inputs ----------------------------------------------------------------------------
    def observe(self, x: float, y: float, yaw: float, stamp: float, speed: Optional[float] = None,
                yaw_rate: Optional[float] = None, slip: Optional[float] = None,
                steer: Optional[float] = None) -> None:
        """A pose measurement taken at ``stamp``. Non-finite values raise and change nothing."""
        vals = [x, y, yaw, stamp] + [v for v in (speed, yaw_rate, slip, steer) if v is not None]
        if not all(math.isfinite(float(v)) for v in vals):
            raise SupsafeError(f"pose measurement must be finite, got x={x}, y={y}, yaw={yaw}, stamp={stamp}, "
                               f"speed={speed}, yaw_rate={yaw_rate}, slip={slip}, steer={steer}")
        stamp = float(stamp)
        if speed is None:
            if self._prev_pose is not None and stamp - self._prev_pose[0] > 1e-3:
                ps, px, py = self._prev_pose
                self._speed_estimate = math.hypot(x - px, y - py) / (stamp - ps)
            speed = self._speed_estimate
        self._prev_pose = (stamp, float(x), float(y))
        s = np.array([x, y, 0.0, speed, yaw, yaw_rate or 0.0, slip or 0.0], dtype=np.float64)
        s[2] = self.steer_at(stamp) if steer is None else float(steer)
        self._meas = s
        self._stamp = stamp

    def command(self, t: float, steer: float, speed: float) -> None:
        """Record the command sent at time ``t`` (it holds until the next one)."""
        if self._commands and t < self._commands[-1][0]:
            t = self._commands[-1][0]  # a clock step backward: keep the log ordered
        self._commands.append((float(t), float(steer), float(speed)))
        # Keep history_s of commands, and always the one in effect before that.
        while len(self._commands) > 2 and self._commands[1][0] < t - self.history_s:
            self._commands.popleft()

    def reset(self) -> None:
        self._commands.clear()
        self._meas = None
        self._stamp = -math.inf
        self._prev_pose = None
        self._speed_estimate = 0.0

    # ---- outputs ---------------------------------------------------------------------------
    @property
    def stamp(self) -> float:
        """Stamp of the latest measurement (-inf before the first)."""
        return self._stamp

    @property
    def has_measurement(self) -> bool:
        return self._meas is not None

    def steer_command_at(self, t: float) -> float:
        """The steering command in effect at time ``t`` (0 before the first)."""
        cmd = 0.0
        for tc, steer, _ in self._commands:
            if tc > t:
                break
            cmd = steer
        return cmd

    def _speed_command_at(self, t: float, default: float) -> float:
        cmd = default
        for tc, _, speed in self._commands:
            if tc > t:
                break
            cmd = speed
        return cmd

    def steer_at(self, t: float) -> float:
        """The steering angle at time ``t``: each command reaches the actuator ``delay`` after it was
        sent, and the angle moves toward it at ``sv_max``."""
        if not self._commands:
            return 0.0
        cmds = self._commands
        delta = cmds[0][1]
        rate = float(self.params.sv_max)
        for k in range(1, len(cmds)):
            t_k = cmds[k][0] + self.delay  # command k starts acting
            if t_k >= t:
                break
            t_next = cmds[k + 1][0] + self.delay if k + 1 < len(cmds) else math.inf
            span = min(t, t_next) - t_k
            target = cmds[k][1]
            step = rate * span
            delta = target if abs(target - delta) <= step else delta + math.copysign(step, target - delta)
        lo, hi = float(self.params.s_min), float(self.params.s_max)
        return min(max(delta, lo), hi)

    def state_at(self, now: float) -> np.ndarray:
        """The estimated state at ``now`` (a copy). Raises when nothing was measured yet."""
        if self._meas is None:
            raise SupsafeError("StateEstimator: no pose measured yet")
        s = self._meas.copy()
        n = int(round((now - self._stamp) / self.dt))
        if not self.predict or n <= 0:
            return s
        n = min(n, 100)  # a watchdog stops the car long before 1 s; never roll out further
        # FIFO after the physics step ending at the stamp: the commands of the last d steps, oldest
        # first (step j, starting at j·dt, pushes the command in effect at j·dt).
        d = self._steer_delay_steps
        pending = np.array([self.steer_command_at(self._stamp - (d - i) * self.dt + 1e-9) for i in range(d)]) \
            if d > 0 else 0.0
        self._vehicle.reset(s, pending)
        actions = np.empty((n, 2))
        for k in range(n):
            tk = self._stamp + k * self.dt + 1e-9  # a command sent at tk acts from the step starting at tk
            actions[k, 0] = self.steer_command_at(tk)
            actions[k, 1] = self._speed_command_at(tk, s[3])
        out = self._vehicle.rollout(actions)[-1]
        return out if np.isfinite(out).all() else s


# ---------------------------------------------------------------------------------------------
# bounded records


class _Ring:
    """The latest ``capacity`` rows of a fixed-width float64 record, with an optional float32
    observation row each. Preallocated (``np.empty``: the pages are touched as rows are written), so
    recording a tick allocates nothing the garbage collector tracks and memory stays bounded."""

    def __init__(self, capacity: int, width: int, obs_dim: int = 0) -> None:
        self.capacity = int(capacity)
        self.rows = np.empty((self.capacity, int(width)), dtype=np.float64)
        self.obs = np.empty((self.capacity, int(obs_dim)), dtype=np.float32) if obs_dim else None
        self.count = 0  #: rows written over the whole run

    def next_index(self) -> int:
        i = self.count % self.capacity
        self.count += 1
        return i

    def __len__(self) -> int:
        return min(self.count, self.capacity)

    def _order(self, a: np.ndarray) -> np.ndarray:
        if self.count <= self.capacity:
            return a[: self.count].copy()
        i = self.count % self.capacity
        return np.concatenate([a[i:], a[:i]])

    def ordered(self) -> np.ndarray:
        """The kept rows, oldest first (a copy)."""
        return self._order(self.rows)

    def ordered_obs(self) -> np.ndarray:
        return self._order(self.obs)

    def column(self, k: int) -> np.ndarray:
        """Column ``k`` of the kept rows (any order; for statistics)."""
        return self.rows[: len(self), k]


class _GcClock:
    """Seconds the garbage collector has run in this process (any thread), from ``gc.callbacks``:
    a tick reads it at its start and end to know how much of its time was a collection."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.collections = 0
        self._start = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.seconds += time.perf_counter() - self._start
            self.collections += 1


_GC_CLOCK = _GcClock()


def gc_clock() -> _GcClock:
    """The process's :class:`_GcClock`, installed in ``gc.callbacks`` on first use (about a
    microsecond per collection)."""
    if not any(cb is _GC_CLOCK for cb in gc.callbacks):
        gc.callbacks.append(_GC_CLOCK)
    return _GC_CLOCK


# ---------------------------------------------------------------------------------------------
# the trainer


_SOURCES_BY_STATUS: dict = {}


def _source_of(status) -> str:
    if not _SOURCES_BY_STATUS:
        from .._core import SupervisorStatus

        _SOURCES_BY_STATUS.update({SupervisorStatus.SAFE: "agent", SupervisorStatus.INTERVENED: "intervened",
                                   SupervisorStatus.NO_SAFE_ACTION: "no_safe_action"})
    return _SOURCES_BY_STATUS[status]


class OnlineTrainer:
    """The online loop. ``agent``: a :class:`~supsafe.rl.td3.TD3` (acts in [-1, 1]); ``supervisor``: a
    :class:`supsafe._core.Supervisor` (or None in drive mode: the agent's action goes out
    unchecked); ``centerline``: the track's centerline (the safe action's pure pursuit).

    Feed it with :meth:`observe_scan` (the observation vector and its stamp) and
    :meth:`observe_pose` (or :meth:`observe_state` for a full state), call :meth:`tick` every
    period, and train either with :meth:`start` / :meth:`stop` (background thread) or by calling
    :meth:`train_until` between ticks. :meth:`summary`, :meth:`tick_log` and :meth:`step_log` report.
    """

    def __init__(self, agent, supervisor, centerline, config: Optional[OnlineConfig] = None, *, buffer=None,
                 estimator: Optional[StateEstimator] = None, clock: Callable[[], float] = time.perf_counter,
                 pure_pursuit_params=None) -> None:
        from .. import _core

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
        self._obs: Optional[np.ndarray] = None
        self._scan_stamp = -math.inf
        # the transition waiting for its next observation: (obs, action, reward, terminated)
        self._pending: Optional[tuple] = None
        self._queue: collections.deque = collections.deque()
        # training state
        self._lock = threading.Lock()          # credits and counters shared with the worker
        self._update_lock = threading.Lock()   # one update (or checkpoint) at a time
        self._credits = 0
        self._wake = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._stopping = False
        self._old_switch: Optional[float] = None
        self._worker_error: Optional[BaseException] = None
        self._checkpoint_request: Optional[tuple] = None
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
        self._backend: Optional[_ProcessBackend] = None
        self.interventions = 0
        self.no_safe_action = 0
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
        self._tick_ring = _Ring(cfg.log_capacity, len(self.TICK_COLUMNS))
        self._step_ring = _Ring(cfg.log_capacity, len(self.STEP_COLUMNS), self._obs_dim)
        self._gc = gc_clock()
        self._cpu0 = 0.0
        self._entry = 0.0
        self._gc0 = 0.0
        self._latency_max = 0.0
        self.late_ticks = 0              # command left after deadline_s
        self.late_ticks_cpu_ok = 0       # ... while the tick's own CPU time stayed within deadline_s
        self.missed_late_start = 0       # missed deadlines whose tick began too late to ask the agent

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
        """The latest pose (and optional twist) taken at ``stamp``; see :class:`StateEstimator`."""
        self.estimator.observe(x, y, yaw, stamp, speed=speed, yaw_rate=yaw_rate, slip=slip)

    def observe_state(self, state, stamp) -> None:
        """A full 7-D state measured at ``stamp`` (a simulator's true state, or a state estimator's)."""
        s = np.asarray(state, dtype=np.float64).reshape(-1)
        if s.shape != (7,):
            raise SupsafeError(f"state must have 7 values [x, y, steer, speed, yaw, yaw_rate, slip], got {np.shape(state)}")
        self.estimator.observe(s[0], s[1], s[4], stamp, speed=s[3], yaw_rate=s[5], slip=s[6], steer=s[2])

    # ---- the tick --------------------------------------------------------------------------
    def tick(self, now: Optional[float] = None, started: Optional[float] = None) -> Command:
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
        self._raise_worker_error()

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
            else:
                speed = cfg.speed
            self._since_pause += 1  # the paper schedule's stop rhythm counts driving periods
            return self._finish(Command(steer, speed, "deadline", tick=k), c0, now, state)

        a_norm = float(min(max(float(action[0]), -1.0), 1.0))
        agent_steer = a_norm * cfg.max_steer
        if self.supervisor is None:
            source, steer, speed = "agent", agent_steer, cfg.speed
            pending_before = math.nan
        else:
            pending_before = self.supervisor.pending_steer
            d = self.supervisor.supervise(state, agent_steer, cfg.speed)
            steer, speed = d.steer, d.speed
            source = _source_of(d.status)
        intervened = source != "agent"
        self.interventions += intervened
        self.no_safe_action += source == "no_safe_action"
        self.steps += 1
        self._since_pause += 1
        reward = -1.0 if intervened else 0.0
        if cfg.train:
            self._pending = (obs, np.array([a_norm], dtype=np.float32), reward, intervened)
            if intervened:
                self.episodes += 1
            if cfg.schedule == "continuous":
                self._grant(cfg.updates_per_tick, cap=True)
        cmd = Command(steer, speed, source, agent_steer=agent_steer, tick=k)
        ring = self._step_ring
        i = ring.next_index()
        row = ring.rows[i]
        row[:8] = (k, now, agent_steer, steer, speed, intervened, reward, pending_before)
        row[8:] = state
        ring.obs[i] = obs
        return self._finish(cmd, c0, now, state)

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
        q = self._queue
        while q:
            o, a, r, o2, term = q.popleft()
            self.buffer.add(o, a, r, o2, term)
            self._stored += 1

    def _ready(self) -> bool:
        return len(self.buffer) > 0 and self._stored >= max(self._learning_starts, 1)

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
            self._backend = _ProcessBackend(self)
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
            try:
                b.stop(self)
            finally:
                self._updates, self._stored, self._dropped = u0 + b.updates, s0 + b.stored, d0 + b.dropped_total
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
            raise SupsafeError("the online trainer's process died")
        if self._worker_error is not None:
            exc, self._worker_error = self._worker_error, None
            raise SupsafeError(f"the online trainer's worker failed: {type(exc).__name__}: {exc}") from exc

    # ---- checkpoints -----------------------------------------------------------------------
    def checkpoint(self, path, extra: Optional[dict] = None, wait: bool = True) -> None:
        """Save the agent and replay buffer (:func:`supsafe.rl.checkpoint.save_checkpoint`). With a
        worker running the save happens between its updates; ``wait`` blocks until it is written
        (never call that from a tick). Without a worker it is written now."""
        if self._backend is not None:
            self._backend.checkpoint(path, {"online": self.summary(), "config": self.config.to_dict(), **(extra or {})},
                                     wait)
            return
        if self._thread is None:
            self._checkpoint_request = (path, extra, None)
            self._do_checkpoint()
            return
        done = threading.Event()
        self._checkpoint_request = (path, extra, done)
        self._wake.set()
        if wait:
            done.wait()
            self._raise_worker_error()

    def _do_checkpoint(self) -> None:
        from ..rl.checkpoint import save_checkpoint

        req, self._checkpoint_request = self._checkpoint_request, None
        if req is None:
            return
        path, extra, done = req
        try:
            with self._update_lock:
                self._drain()
                save_checkpoint(path, self.agent, buffer=self.buffer,
                                extra={"online": self.summary(), "config": self.config.to_dict(), **(extra or {})})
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
            driving = int(np.isin(src, [COMMAND_SOURCES.index(s) for s in ("agent", "intervened", "no_safe_action")]).sum())
            gc_s = ring.column(C("gc_s"))
        else:
            driving, gc_s = 0, np.zeros(0)
        if ring.count > n:  # older ticks were dropped from the records: rate from the kept ones
            upt = (float(ring.column(C("updates")).max() - ring.column(C("updates")).min()) / driving) if driving else 0.0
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
            "missed_deadlines": self.missed_deadlines,
            "missed_deadlines_late_start": self.missed_late_start,
            "late_ticks": self.late_ticks,
            "late_ticks_cpu_within_deadline": self.late_ticks_cpu_ok,
            "watchdog_stops": self.watchdog_stops,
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


# ---------------------------------------------------------------------------------------------
# construction helpers (the ROS node, the real-time driver, the benchmark and the study share them)


def car_vehicle_params(overrides: Optional[dict] = None):
    """The vehicle model the supervisor assumes on a real car: f1tenth_gym's parameters with the
    authors' conservative car values (μ 0.523, m 3.47 kg, a_max 8.5 m/s²), then ``overrides``."""
    from ..sim.reality import CAR_MODEL
    from ..sim.vehicle import params_from_dict

    return params_from_dict({**CAR_MODEL, **(overrides or {})})


def car_supervisor(track_map, *, profile: str = "robust", vehicle=None, kernel=None, cache_dir=None,
                   hold_periods: int = 2, period_s: float = 0.1):
    """A supervisor for a real car on ``track_map``: the kernel (built once and cached, or loaded
    from ``kernel``, a file) over :func:`car_vehicle_params` unless ``vehicle`` says otherwise.

    ``hold_periods``: the robust check certifies the agent's action held for that many control
    periods — in the kernel after each, drivable all along — so that a tick that comes up to
    ``(hold_periods - 1) · period_s`` late (a loaded computer; the F1Tenth mux drops a driver after
    0.2 s anyway) still finds the car in the kernel. The nominal check (one period) trusts every
    tick to be on time. The paper profile's check (0.25 s and 0.5 s) is kept as it is."""
    from .. import _core
    from ..safety.supervisor import get_kernel, kernel_params, make_supervisor

    if isinstance(hold_periods, bool) or not isinstance(hold_periods, int) or not 1 <= hold_periods <= 5:
        raise SupsafeError(f"hold_periods must be an integer in [1, 5], got {hold_periods!r}")
    if kernel is not None:
        from pathlib import Path

        path = Path(kernel)
        if not path.is_file():
            raise SupsafeError(f"{path}: kernel file not found")
        try:
            k = _core.ViabilityKernel.load(str(path), track_map.grid)
        except (RuntimeError, ValueError) as exc:
            raise SupsafeError(f"{path}: {str(exc).removeprefix('supsafe: ')}") from None
    else:
        vp = vehicle if vehicle is not None else car_vehicle_params()
        k, _ = get_kernel(track_map, kernel_params(profile, vehicle=vp), cache_dir=cache_dir)
    params = _core.SupervisorParams.for_kernel(k.params)
    if k.params.to_dict()["profile"] == "robust" and hold_periods > 1:
        params.horizon = hold_periods * period_s
        params.kernel_check_times = [(i + 1) * period_s for i in range(hold_periods)]
    return make_supervisor(track_map, k, supervisor_params=params)


def make_trainer(agent, supervisor, track_map, config: Optional[OnlineConfig] = None, *, vehicle=None,
                 buffer=None, predict: bool = True, clock: Callable[[], float] = time.perf_counter) -> OnlineTrainer:
    """An :class:`OnlineTrainer` whose state estimator rolls late poses forward (``predict``) with
    ``vehicle`` (default :func:`car_vehicle_params`: the model the car supervisor's kernel uses)."""
    vp = vehicle if vehicle is not None else car_vehicle_params()
    est = StateEstimator(vp, dt=0.01, steer_delay_steps=2, predict=predict)
    return OnlineTrainer(agent, supervisor, track_map.centerline, config, buffer=buffer, estimator=est, clock=clock)


# ---------------------------------------------------------------------------------------------
# training in a child process


_C_WRITTEN, _C_GRANTED, _C_DONE, _C_STORED, _C_SEQ, _C_STOP, _C_DROPPED, _C_ERROR = range(8)
_RING_ROWS = 4096


class _ActorView:
    """The agent's actor for the control process: a numpy forward pass over a local copy of the
    parameters, refreshed from shared memory when the trainer published new ones (a sequence
    counter, odd while writing: a torn copy is never used)."""

    def __init__(self, shared: np.ndarray, counters: np.ndarray, sizes, noise: float, seed: int) -> None:
        self._shared, self._ctr = shared, counters
        self._flat = shared.copy()
        self._seq = int(counters[_C_SEQ])
        self._layers = []
        off = 0
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            W = self._flat[off:off + n_in * n_out].reshape(n_in, n_out)
            off += n_in * n_out
            b = self._flat[off:off + n_out]
            off += n_out
            self._layers.append((W, b))
        self._noise = float(noise)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xAC7]))

    def refresh(self) -> None:
        s1 = int(self._ctr[_C_SEQ])
        if s1 == self._seq or s1 & 1:
            return
        tmp = self._shared.copy()
        if int(self._ctr[_C_SEQ]) == s1:  # not rewritten meanwhile
            self._flat[:] = tmp
            self._seq = s1

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        self.refresh()
        h = np.asarray(obs, dtype=np.float32)
        last = len(self._layers) - 1
        for k, (W, b) in enumerate(self._layers):
            h = h @ W + b
            if k < last:
                np.maximum(h, 0.0, out=h)
        a = np.tanh(h)
        if explore and self._noise > 0:
            a = np.clip(a + self._rng.normal(0.0, self._noise, a.shape).astype(np.float32), -1.0, 1.0)
        return a


class _ProcessBackend:
    """TD3 updates in a child process, so that training never holds the control loop's GIL.

    Shared memory carries the transitions (a ring the control loop appends to), the actor's
    parameters (published by the trainer after every actor update) and counters with one writer
    each (rows written, updates granted / done, transitions stored, parameter sequence, stop,
    dropped, error). A pipe carries checkpoints and, at the end, the trained agent and buffer back
    into the control process's objects."""

    def __init__(self, trainer: "OnlineTrainer") -> None:
        import multiprocessing as mp
        from multiprocessing import shared_memory

        agent, buffer = trainer.agent, trainer.buffer
        self._width = buffer.layout.width
        self._layout = buffer.layout
        n_par = int(agent.actor.data.numel())
        self._shm = [shared_memory.SharedMemory(create=True, size=max(1, size)) for size in
                     (_RING_ROWS * self._width * 4, n_par * 4, 8 * 8)]
        self._ring = np.ndarray((_RING_ROWS, self._width), np.float32, buffer=self._shm[0].buf)
        self._par = np.ndarray((n_par,), np.float32, buffer=self._shm[1].buf)
        self._ctr = np.ndarray((8,), np.int64, buffer=self._shm[2].buf)
        self._ctr[:] = 0
        self._par[:] = agent.actor.data.detach().cpu().numpy()
        self.actor = _ActorView(self._par, self._ctr, [agent.obs_dim, *agent.config.hidden_sizes, agent.act_dim],
                                agent.config.exploration_noise, agent.config.seed)
        ctx = mp.get_context("spawn")
        self._wake = ctx.Event()
        self._conn, child = ctx.Pipe()
        spec = {
            "shm": [s.name for s in self._shm], "width": self._width, "n_par": n_par,
            # bytes, not tensors: pickling tensors to a spawned process shares their storage
            # through file descriptors, which is fragile; the child loads these weights-only
            "agent": _to_bytes(agent.state_dict()), "buffer": buffer.state_dict(),
            "learning_starts": int(trainer._learning_starts),
        }
        self._proc = ctx.Process(target=_process_main, args=(spec, child, self._wake), name="supsafe-online-trainer",
                                 daemon=True)
        self._proc.start()
        child.close()
        self._limit = trainer.config.max_backlog_ticks * trainer.config.updates_per_tick
        self.dropped = 0
        self._final = (0, 0, 0)

    # control-process side ------------------------------------------------------------------
    def push(self, obs, action, reward, next_obs, terminated) -> bool:
        w = int(self._ctr[_C_WRITTEN])
        if w - int(self._ctr[_C_STORED]) >= _RING_ROWS:
            return False  # the trainer is more than _RING_ROWS transitions behind: it is not running
        row = self._ring[w % _RING_ROWS]
        L = self._layout
        row[L.obs] = obs
        row[L.action] = action
        row[L.reward] = reward
        row[L.next_obs] = next_obs
        row[L.terminated] = float(terminated)
        self._ctr[_C_WRITTEN] = w + 1  # after the row: the trainer reads only complete rows
        return True

    def grant(self, n: int, cap: bool) -> None:
        g = int(self._ctr[_C_GRANTED]) + n
        if cap:
            done = int(self._ctr[_C_DONE])
            if g - done > self._limit:
                self.dropped += g - done - self._limit
                g = done + self._limit
        self._ctr[_C_GRANTED] = g
        self._wake.set()

    def pending(self) -> int:
        return max(0, int(self._ctr[_C_GRANTED]) - int(self._ctr[_C_DONE])) if self._ctr is not None else 0

    @property
    def updates(self) -> int:
        return int(self._ctr[_C_DONE]) if self._ctr is not None else self._final[0]

    @property
    def stored(self) -> int:
        return int(self._ctr[_C_STORED]) if self._ctr is not None else self._final[1]

    @property
    def dropped_total(self) -> int:
        return self.dropped + (int(self._ctr[_C_DROPPED]) if self._ctr is not None else self._final[2])

    def alive(self) -> bool:
        return self._proc.is_alive() and not self._ctr[_C_ERROR]

    @property
    def pid(self) -> int:
        return self._proc.pid

    def checkpoint(self, path, extra: dict, wait: bool) -> None:
        self._conn.send(("checkpoint", str(path), extra))
        self._wake.set()
        if wait:
            self._reply("checkpointed")

    def _reply(self, what: str, timeout: float = 120.0):
        if not self._conn.poll(timeout):
            raise SupsafeError(f"the online trainer's process did not answer ({what})")
        kind, payload = self._conn.recv()
        if kind == "error":
            raise SupsafeError(f"the online trainer's process failed: {payload}")
        return payload

    def stop(self, trainer: "OnlineTrainer") -> None:
        """Stop the child after it stored every transition; its agent and buffer replace ours."""
        try:
            self._ctr[_C_STOP] = 1
            self._wake.set()
            while True:  # checkpoint acknowledgements may still be queued before the final state
                if not self._conn.poll(120.0):
                    raise SupsafeError("the online trainer's process did not stop")
                kind, payload = self._conn.recv()
                if kind == "error":
                    raise SupsafeError(f"the online trainer's process failed: {payload}")
                if kind == "final":
                    break
            agent_state, buffer_state, losses = payload
            trainer.agent.load_state_dict(_from_bytes(agent_state))
            trainer.buffer.load_state_dict(buffer_state)
            trainer.last_losses = losses
        finally:
            self._proc.join(10.0)
            if self._proc.is_alive():
                self._proc.kill()
            self._conn.close()
            # Keep the final counts, then drop every view of the shared memory before unmapping it.
            self.dropped += max(0, int(self._ctr[_C_GRANTED]) - int(self._ctr[_C_DONE]))  # granted, never run
            self._final = (int(self._ctr[_C_DONE]), int(self._ctr[_C_STORED]), int(self._ctr[_C_DROPPED]))
            self._ring = self._par = self._ctr = None
            self.actor = None
            for s in self._shm:
                s.close()
                s.unlink()


def _to_bytes(state: dict) -> bytes:
    import io

    import torch

    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def _from_bytes(data: bytes) -> dict:
    import io

    import torch

    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)


def _process_main(spec: dict, conn, wake) -> None:
    """The child: store the transitions it finds in the ring, run the updates granted, publish the
    actor, answer checkpoint requests, and at stop send the agent and buffer back."""
    from multiprocessing import shared_memory

    import torch

    from ..rl.checkpoint import save_checkpoint
    from ..rl.replay_buffer import ReplayBuffer
    from ..rl.td3 import TD3, TD3Config

    shms = [shared_memory.SharedMemory(name=n) for n in spec["shm"]]
    ctr = None
    try:
        torch.set_num_threads(1)
        width = spec["width"]
        ring = np.ndarray((_RING_ROWS, width), np.float32, buffer=shms[0].buf)
        par = np.ndarray((spec["n_par"],), np.float32, buffer=shms[1].buf)
        ctr = np.ndarray((8,), np.int64, buffer=shms[2].buf)
        state = _from_bytes(spec["agent"])
        agent = TD3(state["obs_dim"], state["act_dim"], TD3Config.from_dict(state["config"]))
        agent.load_state_dict(state)
        buffer = ReplayBuffer.from_state_dict(spec["buffer"])
        L = buffer.layout
        read = 0
        losses: dict = {}
        actor_updates = agent.actor_opt.step_count

        def drain() -> None:
            nonlocal read
            w = int(ctr[_C_WRITTEN])
            while read < w:
                row = ring[read % _RING_ROWS]
                buffer.add(row[L.obs], row[L.action], row[L.reward][0], row[L.next_obs], row[L.terminated][0] > 0.5)
                read += 1
            ctr[_C_STORED] = read

        while True:
            wake.wait(0.05)
            wake.clear()
            drain()
            while int(ctr[_C_DONE]) < int(ctr[_C_GRANTED]) and not ctr[_C_STOP]:
                drain()
                if len(buffer) == 0 or read < max(spec["learning_starts"], 1):
                    ctr[_C_DROPPED] += int(ctr[_C_GRANTED]) - int(ctr[_C_DONE])
                    ctr[_C_DONE] = int(ctr[_C_GRANTED])
                    break
                losses = agent.update(buffer, 1)
                ctr[_C_DONE] += 1
                if agent.actor_opt.step_count != actor_updates:  # publish the new actor
                    actor_updates = agent.actor_opt.step_count
                    ctr[_C_SEQ] += 1
                    par[:] = agent.actor.data.numpy()
                    ctr[_C_SEQ] += 1
            while conn.poll():
                kind, path, extra = conn.recv()
                if kind == "checkpoint":
                    drain()
                    save_checkpoint(path, agent, buffer=buffer, extra=extra)
                    conn.send(("checkpointed", path))
            if ctr[_C_STOP]:
                drain()
                conn.send(("final", (_to_bytes(agent.state_dict()), buffer.state_dict(), losses)))
                return
    except BaseException as exc:  # noqa: BLE001 - reported to the control process
        try:
            if ctr is not None:
                ctr[_C_ERROR] = 1
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        except Exception:  # noqa: BLE001
            pass
    finally:
        for s in shms:
            s.close()
