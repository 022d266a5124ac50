"""The ROS 2 node: online training (``train``) or supervised driving (``drive``) on an F1Tenth car.

Subscribes ``scan_topic`` (``sensor_msgs/LaserScan``, default ``/scan``) and ``odom_topic``
(``nav_msgs/Odometry``: ``/pf/pose/odom`` from the particle filter by default, ``/ego_racecar/odom``
for the F1Tenth simulator bridge), publishes ``drive_topic`` (``ackermann_msgs/AckermannDriveStamped``,
``/drive``) from a ``rate_hz`` timer. Everything between the messages and the command is
:class:`~supsafe.online.bridge.MessageBridge` over :class:`~supsafe.online.trainer.OnlineTrainer` — the code the
real-time simulator driver runs — built by :func:`build_session`, which needs no ROS (tested without it).

ROS parameters (all with defaults, see :data:`DEFAULTS`): topics; ``map`` (shipped name or map_server
yaml), ``kernel`` (kernel file; empty: build or load the cached car kernel), ``kernel_profile``;
the car kernel's ``modes`` (steering levels; 0: the profile's) and ``mu`` (the floor's friction; 0: the car
model's), and with ``max_speed`` > 0 a kernel of (steering, speed) modes up to it (``speeds`` levels; 0: one
per 0.5 m/s): the car then drives at ``max_speed`` and the supervisor slows it where it must, stops it and
moves it off again (the online agent steers; it does not choose its speed);
``speed``, ``schedule`` (``continuous`` | ``paper``), ``updates_per_tick``, ``batch_size``,
``deadline_ms``, ``watchdog_s``, ``rate_hz``; ``agent`` (a checkpoint to start from; required to
``drive``); ``out_dir`` (checkpoints ``checkpoint.pt`` every ``checkpoint_every_s`` and at shutdown,
``ticks.csv``, ``steps.csv``, ``summary.json``); ``stamp_source``, ``use_twist``, ``predict_pose``;
``seed``; ``frame_id``; ``trainer_mode`` (``thread`` | ``process``: where the updates run);
``gc_mode`` (``manual``: no automatic garbage collection while spinning, the node collects right
after each tick's command is published; ``auto``), ``realtime_priority`` (SCHED_FIFO priority of the
node's thread, 0: leave it; needs root or CAP_SYS_NICE) and ``lock_memory`` (mlockall while
spinning) — see :class:`supsafe.online.tuning.LoopTuning`; what took effect is logged. QoS:
``scan_qos`` (default ``sensor_data``: best effort, hears any LiDAR driver), ``odom_qos`` and
``drive_qos`` (default ``reliable``: the particle filter publishes reliably, the ackermann mux
subscribes reliably) — the profiles of :mod:`supsafe.ros2.qos`. Rates: ``tick_on`` (``timer`` |
``scan``), ``drive_rate_hz`` (each tick's command is sent again at this rate, at least 4 messages
inside the mux's ``mux_timeout_s``) — :class:`supsafe.ros2.pacing.DrivePacer`. The per-tick logs
keep the latest 65536 ticks (1.8 h at 10 Hz): a long run does not grow.

rclpy is imported only inside :func:`run_node` and the node class factory: ``import supsafe.ros2.node``
works without ROS.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SupsafeError
from .pacing import DrivePacer
from .qos import QosSpec, qos_profile

__all__ = ["DEFAULTS", "ROLES", "Session", "build_session", "rclpy_available", "run_node"]

ROLES = ("train", "drive")

#: The node's ROS parameters and their defaults.
DEFAULTS: dict = {
    "scan_topic": "/scan",
    "odom_topic": "/pf/pose/odom",
    "drive_topic": "/drive",
    "map": "lab65",
    "kernel": "",
    "kernel_profile": "robust",
    "max_speed": 0.0,
    "speeds": 0,
    "mu": 0.0,
    "modes": 0,
    "speed": 2.0,
    "schedule": "continuous",
    "updates_per_tick": 20,
    "batch_size": 40,
    "deadline_ms": 20.0,
    "watchdog_s": 0.2,
    "rate_hz": 10.0,
    "agent": "",
    "out_dir": "supsafe_run",
    "checkpoint_every_s": 30.0,
    "stamp_source": "header",
    "use_twist": "auto",
    "predict_pose": True,
    "seed": 0,
    "frame_id": "base_link",
    "trainer_mode": "thread",
    "gc_mode": "manual",
    "realtime_priority": 0,
    "lock_memory": False,
    "scan_qos": "sensor_data",
    "odom_qos": "reliable",
    "drive_qos": "reliable",
    "drive_rate_hz": 20.0,
    "mux_timeout_s": 0.2,
    "tick_on": "timer",
}


def rclpy_available() -> bool:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


def _require_rclpy():
    try:
        import rclpy
        from ackermann_msgs.msg import AckermannDriveStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import LaserScan
    except ImportError as exc:
        raise SupsafeError(
            f"supsafe ros2 needs ROS 2 (rclpy, sensor_msgs, nav_msgs, ackermann_msgs): {exc.name or exc} is not "
            "installed here; source your ROS 2 setup (e.g. /opt/ros/humble/setup.bash) and install "
            "ros-<distro>-ackermann-msgs"
        ) from None
    return rclpy, LaserScan, Odometry, AckermannDriveStamped


@dataclass
class Session:
    """What the node runs, built without ROS: the trainer, the bridge and where files go."""

    role: str
    params: dict
    trainer: Any
    bridge: Any
    out_dir: Path | None
    tuning: Any = None  #: the :class:`~supsafe.online.tuning.LoopTuning` of the node's loop
    pacer: Any = None  #: the :class:`~supsafe.ros2.pacing.DrivePacer`: when to tick, when to send again

    def __post_init__(self) -> None:
        # the checkpoint there was before this session: one rewritten since is this session's trainer's
        self._checkpoint_at_start = _file_stamp(self.checkpoint_path)

    @property
    def checkpoint_path(self) -> Path | None:
        return None if self.out_dir is None else self.out_dir / "checkpoint.pt"

    def save(self, final: bool = False) -> str:
        """Checkpoint (train; a failure raises). ``final``: :meth:`shut_down` instead, whose line it returns."""
        if final:
            return self.shut_down()
        tr = self.trainer
        if self.out_dir is None:
            return ""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if self.role == "train":
            tr.checkpoint(self.checkpoint_path, extra={"ros_params": self.params}, wait=not tr.running)
        return ""

    def shut_down(self) -> str:
        """Stop the trainer, then write the final checkpoint (train), ``ticks.csv``, ``steps.csv``,
        ``recording.csv`` and ``summary.json`` (each atomically), each on its own: a dead trainer or a full
        disk costs only what it must. After the trainer died the checkpoint holds every transition (this
        process's copy of them) and the newest agent this process can reach (:meth:`_newest_agent`).
        Returns "" when all went well, else one line: what failed and what was not written (also in
        ``summary.json``: ``trainer_error``, ``final_checkpoint``, ``not_written``). Never raises for these."""
        from ..online.recording import save_recording, write_columns, write_text_atomically

        tr = self.trainer
        trainer_error = None
        try:
            tr.stop()  # a dead trainer's process answers at once (it raises, naming the signal)
        except Exception as exc:  # noqa: BLE001 - whatever stopped the trainer must not cost the files
            trainer_error = str(exc) if isinstance(exc, SupsafeError) else f"{type(exc).__name__}: {exc}"
        out = self.out_dir
        if out is None:
            return trainer_error or ""
        not_written: list = []
        final_checkpoint = None

        def attempt(name: str, write) -> None:
            try:
                write()
            except Exception as exc:  # noqa: BLE001 - one file lost, not the others
                not_written.append(f"{name} ({' '.join(str(exc).split()) or type(exc).__name__})")

        attempt("the run directory", lambda: out.mkdir(parents=True, exist_ok=True))
        if not not_written:
            if self.role == "train":
                def checkpoint() -> None:
                    nonlocal final_checkpoint
                    agent = self._newest_agent() if trainer_error is not None else "the trained agent"
                    tr.checkpoint(self.checkpoint_path, extra={"ros_params": self.params}, wait=True)
                    final_checkpoint = f"{agent} and all {len(tr.buffer)} transitions"

                attempt("checkpoint.pt", checkpoint)
            steps = tr.step_log()
            columns = {k: v for k, v in steps.items() if k != "obs"}
            attempt("ticks.csv", lambda: write_columns(out / "ticks.csv", tr.tick_log()))
            attempt("steps.csv", lambda: write_columns(out / "steps.csv", columns))
            attempt("recording.csv", lambda: save_recording(out / "recording.csv", steps))
            summary = {**tr.summary(), **self.bridge.counters(), "role": self.role, "trainer_error": trainer_error,
                       "final_checkpoint": final_checkpoint, "not_written": list(not_written)}
            attempt("summary.json", lambda: write_text_atomically(out / "summary.json",
                                                                  json.dumps(summary, indent=2) + "\n"))
        if trainer_error is None and not not_written:
            return ""
        parts = [trainer_error] if trainer_error is not None else []
        if trainer_error is not None and final_checkpoint is not None:
            parts.append(f"checkpoint.pt holds {final_checkpoint}")
        parts.append(f"not written: {', '.join(not_written)}" if not_written else "the logs are written")
        return "; ".join(parts)

    def _newest_agent(self) -> str:
        """After the trainer died: make the trainer's agent the newest one this process can reach, and say which:
        this process's own (a dead trainer *process*'s agent is lost with it: this process holds the agent the
        process started from) or, when it has more updates, the one in this session's last checkpoint."""
        from ..rl.checkpoint import load_checkpoint

        tr, path = self.trainer, self.checkpoint_path
        own = int(tr.agent.updates)
        if path is None or _file_stamp(path) in (None, self._checkpoint_at_start):
            return f"this process's agent ({own} updates)"
        try:
            last = load_checkpoint(path, obs_dim=tr.agent.obs_dim, act_dim=tr.agent.act_dim).agent
        except SupsafeError:
            return f"this process's agent ({own} updates; the last checkpoint is unreadable)"
        if int(last.updates) <= own:
            return f"this process's agent ({own} updates)"
        tr.agent = last
        return f"the agent of the last checkpoint ({int(last.updates)} updates)"


def _file_stamp(path: Path | None) -> tuple | None:
    """What tells one version of a file from the next (an atomic rewrite is a new inode)."""
    try:
        st = path.stat() if path is not None else None
    except OSError:
        return None
    return None if st is None else (st.st_ino, st.st_mtime_ns, st.st_size)


def _check(params: dict) -> dict:
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise SupsafeError(f"unknown node parameter(s) {sorted(unknown)}; known: {', '.join(DEFAULTS)}")
    p = {**DEFAULTS, **params}
    for k, v in DEFAULTS.items():
        if isinstance(v, bool):
            if not isinstance(p[k], bool):
                raise SupsafeError(f"parameter {k} must be true or false, got {p[k]!r}")
        elif isinstance(v, (int, float)) and (isinstance(p[k], bool) or not isinstance(p[k], (int, float))):
            raise SupsafeError(f"parameter {k} must be a number, got {p[k]!r}")
    if p["rate_hz"] <= 0:
        raise SupsafeError(f"parameter rate_hz must be > 0, got {p['rate_hz']}")
    for k, allowed in (("trainer_mode", ("thread", "process")), ("gc_mode", ("manual", "auto"))):
        if p[k] not in allowed:
            raise SupsafeError(f"parameter {k} must be one of {', '.join(allowed)}, got {p[k]!r}")
    if not isinstance(p["realtime_priority"], int) or not 0 <= p["realtime_priority"] <= 99:
        raise SupsafeError(f"parameter realtime_priority must be an integer in [0, 99], got {p['realtime_priority']!r}")
    for k in ("scan_qos", "odom_qos", "drive_qos"):
        qos_profile(p[k], k)
    _check_kernel_params(p)
    return p


def _check_kernel_params(p: dict) -> None:
    """The car kernel's parameters: 0 means not set; speeds needs max_speed; a kernel file holds its own."""
    for k in ("max_speed", "mu"):
        if not (math.isfinite(p[k]) and p[k] >= 0):
            raise SupsafeError(f"parameter {k} must be a number >= 0 (0: not set), got {p[k]!r}")
    for k, least in (("speeds", 2), ("modes", 1)):
        if not isinstance(p[k], int) or (p[k] != 0 and p[k] < least):
            raise SupsafeError(f"parameter {k} must be 0 (not set) or an integer >= {least}, got {p[k]!r}")
    if p["speeds"] and not p["max_speed"]:
        raise SupsafeError("parameter speeds is the speed kernel's: set max_speed too")
    if p["kernel"] and (p["speeds"] or p["mu"] or p["modes"]):
        raise SupsafeError("parameters speeds, mu and modes build a kernel: a kernel file holds its own")
    if p["max_speed"] and p["speed"] not in (DEFAULTS["speed"], p["max_speed"]):
        raise SupsafeError(f"parameter speed {p['speed']:g} with max_speed {p['max_speed']:g}: over a kernel of speed "
                           "modes the car drives at max_speed")


def car_kernel_settings(p: dict) -> dict:
    """:func:`~supsafe.online.car.car_kernel_params`' arguments from the node's parameters (0: not set)."""
    return {"max_speed": p["max_speed"] or None, "speeds": p["speeds"] or None, "mu": p["mu"] or None,
            "modes": p["modes"] or None}


def build_session(role: str, params: dict | None = None, *, clock=time.perf_counter) -> Session:
    """The trainer and bridge a node with these parameters runs (see :data:`DEFAULTS`)."""
    from ..online.car import car_kernel_params, car_supervisor, car_vehicle_params, make_trainer
    from ..online.config import OnlineConfig
    from ..rl.checkpoint import load_checkpoint
    from ..rl.td3 import TD3, TD3Config
    from ..track.maps import load_map
    from .bridge import MessageBridge

    if role not in ROLES:
        raise SupsafeError(f"role must be one of {ROLES}, got {role!r}")
    p = _check(dict(params or {}))
    pacer = DrivePacer(p["rate_hz"], p["drive_rate_hz"], p["mux_timeout_s"], p["tick_on"])
    track = load_map(p["map"], require_centerline=True)
    settings = car_kernel_settings(p)
    kernel_parameters = None if p["kernel"] else car_kernel_params(p["kernel_profile"], **settings)
    supervisor = car_supervisor(track, profile=p["kernel_profile"], kernel=p["kernel"] or None,
                                kernel_parameters=kernel_parameters)
    top = float(supervisor.speed)
    if p["kernel"] and p["max_speed"] and not (supervisor.speed_modes and abs(top - p["max_speed"]) < 1e-9):
        raise SupsafeError(f"{p['kernel']}: not a kernel of speed modes up to {p['max_speed']:g} m/s (max_speed)")
    # Over a kernel of speed modes the agent asks for the top speed (supervise_action), the fallbacks too;
    # over a constant-speed kernel the car drives at its speed (a narrow map's may be under the default).
    if not supervisor.speed_modes and p["speed"] not in (DEFAULTS["speed"], top):
        raise SupsafeError(f"parameter speed {p['speed']:g}: the kernel certifies {top:g} m/s only (leave speed out, "
                           "or give a kernel built at that speed)")
    speed = top
    if p["agent"]:
        ck = load_checkpoint(p["agent"], obs_dim=20, act_dim=1)
        agent, buffer = ck.agent, (ck.buffer if role == "train" else None)  # training continues with its data
    elif role == "drive":
        raise SupsafeError("drive needs an agent: set the parameter agent to a checkpoint (agent.pt / checkpoint.pt)")
    else:
        agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=int(p["seed"]), batch_size=int(p["batch_size"])))
        buffer = None
    config = OnlineConfig(schedule=p["schedule"], period_s=1.0 / p["rate_hz"], deadline_s=p["deadline_ms"] / 1e3,
                          watchdog_s=p["watchdog_s"], speed=speed, updates_per_tick=int(p["updates_per_tick"]),
                          train=role == "train")
    vehicle = car_vehicle_params(None if settings["mu"] is None else {"mu": settings["mu"]})  # the kernel's model
    trainer = make_trainer(agent, supervisor, track, config, vehicle=vehicle, buffer=buffer,
                           predict=bool(p["predict_pose"]), clock=clock)
    bridge = MessageBridge(trainer, stamp_source=p["stamp_source"], use_twist=p["use_twist"], frame_id=p["frame_id"])
    out = Path(p["out_dir"]) if p["out_dir"] else None
    from ..online.tuning import LoopTuning

    # rclpy's timer does the waiting: nothing to spin; the trainer runs at a lower priority
    tuning = LoopTuning(spin_s=0.0, gc=p["gc_mode"], priority=p["realtime_priority"] or None,
                        lock_memory=p["lock_memory"], tick_cpu=None, trainer_nice=10).validate()
    return Session(role, p, trainer, bridge, out, tuning, pacer)


def run_node(role: str, overrides: dict | None = None, ros_args: list | None = None) -> int:
    """Start rclpy, run the node until shutdown (Ctrl-C), save, and return 0."""
    rclpy, LaserScan, Odometry, AckermannDriveStamped = _require_rclpy()
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from ..online.tuning import AppliedTuning, collect_after_tick

    rclpy.init(args=ros_args)

    def qos(spec: QosSpec) -> QoSProfile:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
                          reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable"
                          else ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

    class SupsafeNode(Node):
        def __init__(self) -> None:
            super().__init__(f"supsafe_{role}")
            for name, default in DEFAULTS.items():
                self.declare_parameter(name, (overrides or {}).get(name, default))
            params = {name: self.get_parameter(name).value for name in DEFAULTS}
            self.session = build_session(role, params)
            self.session.bridge.drive_type = AckermannDriveStamped
            self.pacer = self.session.pacer
            self._pub = self.create_publisher(AckermannDriveStamped, params["drive_topic"],
                                              qos(qos_profile(params["drive_qos"])))
            self.create_subscription(LaserScan, params["scan_topic"], self._on_scan,
                                     qos(qos_profile(params["scan_qos"])))
            self.create_subscription(Odometry, params["odom_topic"], self._on_odom,
                                     qos(qos_profile(params["odom_qos"])))
            # timer ticks every period; scan ticks come from the scan callback, this timer is their fallback
            self._tick_timer = self.create_timer(
                self.pacer.period_s if self.pacer.tick_on == "timer" else self.pacer.fallback_s, self._on_tick_timer)
            # reset on every tick, so each repeat goes out one drive period after the last message
            self._repeat_timer = self.create_timer(self.pacer.drive_period_s, self._on_repeat)
            if role == "train":
                self.session.trainer.start(params["trainer_mode"])
                if params["checkpoint_every_s"] > 0:
                    self.create_timer(float(params["checkpoint_every_s"]), self._on_checkpoint_timer)
            self._ticks = 0
            self._manual_gc = self.session.tuning.gc == "manual"
            self.get_logger().info(
                f"supsafe {role}: map {params['map']}, {params['schedule']} schedule, "
                f"{self.session.trainer.config.speed:g} m/s, "
                f"{params['scan_topic']} + {params['odom_topic']} -> {params['drive_topic']}")

        def _now(self) -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        def _on_scan(self, msg) -> None:
            now = self._now()
            if not self.session.bridge.on_scan(msg, now):
                self.get_logger().warn(self.session.bridge.last_error, throttle_duration_sec=1.0)
            elif self.pacer.tick_on_scan(now):
                self._tick_timer.reset()
                self._on_tick()

        def _on_tick_timer(self) -> None:
            if self.pacer.tick_on == "timer" or self.pacer.timer_tick_due(self._now()):
                self._on_tick()

        def _on_repeat(self) -> None:
            drive = self.pacer.repeat(self._now())
            if drive is not None:
                self._pub.publish(drive)

        def _send(self, now: float, drive) -> None:
            self._pub.publish(drive)
            self.pacer.ticked(now, drive)
            self._repeat_timer.reset()

        def _on_checkpoint_timer(self) -> None:
            try:
                self.session.save()
            except (SupsafeError, OSError) as exc:  # a dead trainer, a full disk: the node goes on, the ticks stop
                self.get_logger().error(f"checkpoint not written: {exc}")

        def _on_odom(self, msg) -> None:
            if not self.session.bridge.on_odom(msg, self._now()):
                self.get_logger().warn(self.session.bridge.last_error, throttle_duration_sec=1.0)

        def _on_tick(self) -> None:
            now = self._now()
            try:
                cmd, drive = self.session.bridge.tick(now)
            except SupsafeError as exc:  # the trainer's worker failed: stop the car, say why
                self._send(now, self.session.bridge.drive_stop(now))
                self.get_logger().error(str(exc), throttle_duration_sec=1.0)
                return
            self._send(now, drive)
            if self._manual_gc:  # the command is out: collect now, not inside the next tick
                collect_after_tick(self._ticks)
            self._ticks += 1
            if cmd.source == "watchdog":
                self.get_logger().warn("no fresh scan/pose for 0.2 s: stopping", throttle_duration_sec=1.0)
            notice = self.session.trainer.operator_notice()  # stopped for good, or driving again
            if notice:
                self.get_logger().warn(notice)

    node = SupsafeNode()
    import gc

    gc.collect()
    gc.freeze()  # what the set-up built stays out of the collector's scans during the run
    tuned = AppliedTuning(node.session.tuning, node.session.trainer).__enter__()
    node.get_logger().info(f"loop tuning: {tuned.applied}")
    problem = ""
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        tuned.close()
        try:
            node._pub.publish(node.session.bridge.drive_stop(node._now()))
        finally:
            problem = node.session.save(final=True)  # never raises: says what failed and was not written
            if problem:
                node.get_logger().error(problem)
            node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()
    if problem:
        raise SupsafeError(problem)
    return 0


def _one_line_exit(role: str, argv: list | None) -> int:
    """The colcon executables end like the CLI: an error is one line on stderr and exit status 2."""
    try:
        return run_node(role, ros_args=argv)
    except SupsafeError as exc:
        print(f"supsafe: error: {exc}", file=sys.stderr)
        return 2


def main_train(argv: list | None = None) -> int:
    """Console entry point of the colcon package: ``ros2 run supsafe_ros train``."""
    return _one_line_exit("train", argv)


def main_drive(argv: list | None = None) -> int:
    """Console entry point of the colcon package: ``ros2 run supsafe_ros drive``."""
    return _one_line_exit("drive", argv)
