"""The offline check of a recorded drive (``supsafe bag check``): for every drive command of a bag,
would the supervisor have accepted it, where would it have intervened, and where was the car
outside the kernel.

Two ways to know the state the supervisor would have checked:

* **decisions** — a supsafe recording (``/supsafe/decision``) carries the exact 7-D state and
  actuator-FIFO assumption its supervisor checked, and the agent's command: the check replays each
  (``pending_steer`` set, then ``supervise``), so with the run's kernel it gives the run's own
  decisions back, status for status;
* **reconstructed** — a bag from a car has only poses (``nav_msgs/msg/Odometry``) and commands
  (``ackermann_msgs/msg/AckermannDriveStamped``): the state at each command is rebuilt by the online
  loop's :class:`~supsafe.online.estimator.StateEstimator` — pose and twist of the latest odometry
  (speed from pose differences when the twist is zero, as a particle filter publishes it), the
  steering angle modelled from the commands sent before (delay, rate limit), rolled forward to the
  command's time — and the FIFO assumption is the previous command. Steering, slip and the FIFO are
  modelled, not measured, so a check near the kernel's edge can differ from what a supervisor on
  the car decided; all times are the bag's log times.

Topics are picked by type; when a type has several topics, the usual F1Tenth name wins
(``/drive``, ``/pf/pose/odom`` then ``/odom``, ``/scan``), else the choice must be given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SupsafeError
from ..online.estimator import StateEstimator
from ..online.messages import drive_to_command, odometry_to_pose
from ..safety.supervised_action import STATUS_NAMES
from .bag_reader import Bag, read_decisions
from .ros_types import DECISION_TYPE, DRIVE_TYPE, ODOMETRY_TYPE, SCAN_TYPE

__all__ = ["PREFERRED_TOPICS", "CommandCheck", "BagCheck", "check_bag", "pick_topic", "select_topics",
           "plot_bag_check"]

#: Topic names preferred when a bag has several topics of a type, best first.
PREFERRED_TOPICS = {
    DRIVE_TYPE: ("/drive",),
    ODOMETRY_TYPE: ("/pf/pose/odom", "/odom"),
    SCAN_TYPE: ("/scan",),
}


@dataclass(frozen=True)
class CommandCheck:
    """One drive command and the supervisor's verdict on it."""

    time_s: float  #: the command's time [s] (the bag's clock)
    state: np.ndarray  #: the 7-D state checked
    steer: float  #: the command checked [rad]
    speed: float  #: [m/s]
    status: str  #: the supervisor's status now ("safe" = accepted)
    applied_steer: float  #: what it would have applied
    applied_speed: float
    in_kernel: bool  #: the state's pose (and steering) in the kernel
    recorded_status: str = ""  #: the recording's own status ("" when it has none)

    @property
    def accepted(self) -> bool:
        return self.status == "safe"


@dataclass
class BagCheck:
    """What :func:`check_bag` found."""

    bag: str
    method: str  #: "decisions" or "reconstructed"
    topics: dict  #: role (scan, pose, drive, decision) -> topic used ("" when absent)
    counts: dict  #: role -> messages read
    commands: list = field(default_factory=list)  #: the :class:`CommandCheck` of every command checked
    skipped_before_pose: int = 0  #: commands sent before the first pose (not checkable)

    def summary(self) -> dict:
        c = self.commands
        interventions = [k for k in c if not k.accepted]
        out_of_kernel = [k.in_kernel is False for k in c]
        left = [i for i in range(len(c)) if out_of_kernel[i] and (i == 0 or not out_of_kernel[i - 1])]
        recorded = [k for k in c if k.recorded_status]
        return {
            "bag": self.bag, "method": self.method, "topics": self.topics, "counts": self.counts,
            "commands": len(c),
            "accepted": len(c) - len(interventions),
            "interventions": len(interventions),
            "no_safe_action": sum(k.status == "no_safe_action" for k in c),
            "intervention_times_s": [round(k.time_s, 6) for k in interventions],
            "outside_kernel": int(sum(out_of_kernel)),
            "left_kernel": [{"time_s": round(c[i].time_s, 6), "x": float(c[i].state[0]), "y": float(c[i].state[1])}
                            for i in left],
            "skipped_before_pose": self.skipped_before_pose,
            "recorded_commands": len(recorded),
            "recorded_interventions": sum(k.recorded_status != "safe" for k in recorded),
            "status_matches": sum(k.recorded_status == k.status for k in recorded),
        }


def pick_topic(bag: Bag, type_name: str, given: str | None, role: str, required: bool) -> str:
    """The topic of ``type_name`` to read: ``given`` (checked), the only one, or the preferred name."""
    topics = bag.topics_of_type(type_name)
    if given is not None:
        if given not in bag.topics:
            raise SupsafeError(f"{bag.path}: no topic {given} (topics: {_listing(bag)})")
        if bag.topics[given] != type_name:
            raise SupsafeError(f"{bag.path}: topic {given} is {bag.topics[given]}, not {type_name}")
        return given
    if len(topics) == 1:
        return topics[0]
    for name in PREFERRED_TOPICS.get(type_name, ()):
        if name in topics:
            return name
    if topics:
        raise SupsafeError(f"{bag.path}: several {type_name} topics ({', '.join(topics)}): choose the {role} "
                           f"topic with --{role}-topic")
    if required:
        raise SupsafeError(f"{bag.path}: no {type_name} topic for the {role} (topics: {_listing(bag)})")
    return ""


def select_topics(bag: Bag, *, scan_topic: str | None = None, pose_topic: str | None = None,
                  drive_topic: str | None = None, reconstruct: bool = False) -> dict:
    """The topic of each role (``scan``, ``pose``, ``drive``, ``decision``; "" when absent) a check of
    ``bag`` reads; raises when a needed one is missing (poses and commands, unless the bag has
    supsafe's decisions and ``reconstruct`` is off) or ambiguous."""
    decisions = bag.topics_of_type(DECISION_TYPE)
    needed = not decisions or reconstruct
    return {"scan": pick_topic(bag, SCAN_TYPE, scan_topic, "scan", required=False),
            "pose": pick_topic(bag, ODOMETRY_TYPE, pose_topic, "pose", required=needed),
            "drive": pick_topic(bag, DRIVE_TYPE, drive_topic, "drive", required=needed),
            "decision": decisions[0] if decisions else ""}


def _listing(bag: Bag) -> str:
    return ", ".join(f"{t} [{ty}]" for t, ty in sorted(bag.topics.items())) or "none"


def check_bag(path, supervisor, kernel, *, scan_topic: str | None = None, pose_topic: str | None = None,
              drive_topic: str | None = None, reconstruct: bool = False, estimator: StateEstimator | None = None
              ) -> BagCheck:
    """Check every drive command of the bag at ``path`` with ``supervisor`` (a
    :class:`supsafe._core.Supervisor`, changed by the check) over ``kernel``. Uses the recorded
    decisions when the bag has them, unless ``reconstruct`` (then, as for a car's bag, the state
    is rebuilt from poses and commands by ``estimator``, default
    ``StateEstimator(predict=True)``)."""
    with Bag(path) as bag:
        topics = select_topics(bag, scan_topic=scan_topic, pose_topic=pose_topic, drive_topic=drive_topic,
                               reconstruct=reconstruct)
        scan, pose, drive, decision_topic = (topics[r] for r in ("scan", "pose", "drive", "decision"))
        counts = {role: 0 for role in topics}
        roles = {t: r for r, t in topics.items() if t}
        if decision_topic and not reconstruct:
            for m in bag.messages([t for t in (scan, pose, drive) if t]):
                counts[roles[m.topic]] += 1
            result = BagCheck(str(path), "decisions", topics, counts)
        else:
            result = BagCheck(str(path), "reconstructed", topics, counts)
            _check_reconstructed(bag, result, roles, supervisor, kernel, estimator)
            return result
    decisions = read_decisions(path)
    counts["decision"] = len(decisions)
    for d in decisions:
        supervisor.pending_steer = float(d["pending_steer"])
        state = d["state"]
        decision = supervisor.supervise(state, float(d["agent_steer"]), float(d["agent_speed"]))
        result.commands.append(_verdict(d["log_time_ns"] * 1e-9, state, float(d["agent_steer"]),
                                        float(d["agent_speed"]), decision, kernel, recorded=str(d["status"])))
    return result


def _verdict(t: float, state, steer: float, speed: float, decision, kernel, recorded: str = "") -> CommandCheck:
    s = np.asarray(state, dtype=np.float64)
    inside = bool(kernel.is_safe(s[0], s[1], s[4], s[2])) if np.isfinite(s).all() else False
    return CommandCheck(time_s=t, state=s.copy(), steer=steer, speed=speed, status=STATUS_NAMES[decision.status],
                        applied_steer=float(decision.steer), applied_speed=float(decision.speed), in_kernel=inside,
                        recorded_status=recorded)


def _check_reconstructed(bag: Bag, result: BagCheck, roles: dict, supervisor, kernel,
                         estimator: StateEstimator | None) -> None:
    est = estimator if estimator is not None else StateEstimator(predict=True)
    previous_steer = 0.0
    for m in bag.messages(list(roles)):
        role = roles[m.topic]
        result.counts[role] += 1
        t = m.log_time_ns * 1e-9
        if role == "pose":
            p = odometry_to_pose(m.message)
            twist = p["has_twist"]
            est.observe(p["x"], p["y"], p["yaw"], t, speed=p["speed"] if twist else None,
                        yaw_rate=p["yaw_rate"] if twist else None, slip=p["slip"] if twist else None)
        elif role == "drive":
            steer, speed, _ = drive_to_command(m.message)
            if not est.has_measurement:
                result.skipped_before_pose += 1
            else:
                state = est.state_at(t)
                supervisor.pending_steer = previous_steer  # the FIFO holds the command sent before
                decision = supervisor.supervise(state, steer, speed)
                result.commands.append(_verdict(t, state, steer, speed, decision, kernel))
            est.command(t, steer, speed)
            previous_steer = steer


def plot_bag_check(check: BagCheck, track_map, path) -> Path:
    """A PNG of the checked drive over the map: the path, the commands the supervisor would have
    replaced (red crosses) and where the car left the kernel (orange circles)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 6.0), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    img = np.asarray(track_map.image)
    h, w = img.shape[:2]
    ox, oy, res = float(track_map.origin[0]), float(track_map.origin[1]), float(track_map.resolution)
    ax.imshow(img, cmap="gray", origin="upper", extent=(ox, ox + w * res, oy, oy + h * res), vmin=0, vmax=255)
    c = check.commands
    if c:
        xy = np.array([k.state[:2] for k in c])
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=0.8, label="path")
        bad = np.array([not k.accepted for k in c])
        if bad.any():
            ax.plot(xy[bad, 0], xy[bad, 1], "x", color="tab:red", ms=5, label=f"would intervene ({int(bad.sum())})")
        left = check.summary()["left_kernel"]
        if left:
            ax.plot([p["x"] for p in left], [p["y"] for p in left], "o", mfc="none", color="tab:orange", ms=7,
                    label=f"left the kernel ({len(left)})")
        pad = 1.0
        ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
        ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
        ax.legend(loc="best", fontsize=8)
    s = check.summary()
    ax.set_title(f"{Path(check.bag).name}: {s['commands']} commands, {s['interventions']} interventions "
                 f"({check.method})", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    return path
