"""The soak: the supervised car driven for a long time by a random or an adversarial agent, every
physics step's pose checked against the walls by :mod:`supsafe.safety.footprint_check` (code that
shares nothing with the simulator's collision test).

Cars start at random states the kernel calls safe (driving at the kernel's speed — a speed kernel's
highest level with safe states —, wheels straight) and restart from a new one after ``episode_steps``
planner steps or after the simulator flags a collision (only without the supervisor). Each planner
step (0.1 s) the agent proposes a steering (and, over a kernel of speed modes, a speed), the
supervisor decides from the car's true state, and the decision is held for the period's physics
steps (0.01 s each), every one of which is checked.

Stops: a car that comes to rest while the supervisor commands a stop the agent did not ask for is a
*stop*. Over a constant-speed kernel (no certified way to move off) the car then restarts elsewhere,
as before. Over a kernel of speed modes it stays where it stopped, and the soak measures its
liveness: how long until it moves again (a *restart*), and whether the kernel had a moving mode at
the car's standstill state (``safe_modes`` with a speed command above 0 from the stopped speed bin)
at some planner step of the stop, and how long from the first such step until the car moved. A stop
still standing when its car's episode (or the soak) ends is *unfinished*; its time so far counts.

Agents: ``random`` holds a steering drawn uniformly over the steering range (and over a speed kernel
a speed drawn uniformly in [0, top speed]) for a random number of steps (a new one with probability
0.2 each step); ``adversarial`` steers at full lock towards the nearest occupied cell of the map, at
the top speed.

Profiles: ``nominal`` is the simulator's car (f1tenth_gym's, the kernel's model); ``reality`` is
:class:`~supsafe.sim.reality.RealityEnv` with the default :class:`~supsafe.sim.reality.RealityProfile`
(friction zones, extra steering delay, servo offset, speed lag, period jitter), one car per env,
stepped physics step by physics step through its public ``hold`` / ``advance``. ``mu_scale`` scales
the simulated friction (nominal: the kernel model's μ; reality: the profile's μ range) while the
kernel and the supervisor keep their model.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.ndimage import distance_transform_edt

from .. import _core
from ..errors import SupsafeError
from ..sim.reality import RealityEnv, RealityProfile
from ..sim.simulator import INFO_INDEX, SimSettings, make_simulator
from ..validation import float_in_range, positive_int
from .footprint_check import FootprintChecker
from .kernel import load_kernel
from .kernel_cache import get_kernel
from .supervised_action import FALLBACK_NAMES
from .supervisor import make_supervisor

__all__ = ["AGENTS", "PROFILES", "KernelStarts", "SoakConfig", "moving_modes_mask", "run_soak", "start_speed"]

AGENTS = ("random", "adversarial")
PROFILES = ("nominal", "reality")
#: Contacts kept in the result, each car's first in a period (the count is exact; the list is for inspection).
KEEP_CONTACTS = 20
#: Unfinished stops kept in the result (where a car stood until its episode ended).
KEEP_STUCK = 10
#: Planner steps of poses gathered before they are checked in one numpy call.
CHECK_EVERY = 50
#: Below this speed [m/s] a car that was told to stop counts as stopped.
AT_REST = 0.05
_INTERVENED, _NO_SAFE_ACTION = _core.SupervisorStatus.INTERVENED, _core.SupervisorStatus.NO_SAFE_ACTION


@dataclass(frozen=True)
class SoakConfig:
    steps: int = 100_000          #: planner steps, all cars together
    agent: str = "random"
    profile: str = "nominal"
    mu_scale: float = 1.0         #: simulated friction / the model's
    seed: int = 0
    cars: int = 16                #: cars driven side by side (one simulator; reality: one env each)
    episode_steps: int = 600      #: planner steps before a car restarts elsewhere
    supervised: bool = True       #: False: the agent drives alone (shows that the check finds contacts)

    def validate(self) -> SoakConfig:
        positive_int("steps", self.steps)
        positive_int("cars", self.cars)
        positive_int("episode_steps", self.episode_steps)
        if self.agent not in AGENTS:
            raise SupsafeError(f"unknown agent '{self.agent}' (expected {' or '.join(AGENTS)})")
        if self.profile not in PROFILES:
            raise SupsafeError(f"unknown profile '{self.profile}' (expected {' or '.join(PROFILES)})")
        float_in_range("mu_scale", self.mu_scale, lo=0.0, lo_open=True)
        return self


class KernelStarts:
    """Random starts inside a kernel: 7-D states at ``speed`` with the wheels straight whose pose the
    kernel calls safe (for the straight steering bin, at ``speed``'s speed bin) and whose footprint
    ``checker`` finds clear — a safe cell drawn uniformly, a point drawn uniformly in it."""

    def __init__(self, kernel: _core.ViabilityKernel, checker: FootprintChecker, speed: float) -> None:
        self.kernel, self.checker, self.speed = kernel, checker, float(speed)
        self.speed_bin = kernel.speed_bin(self.speed)
        if self.speed_bin < 0:
            raise SupsafeError(f"start speed {self.speed:g} m/s is outside the kernel's speed bins")
        self.safe = np.flatnonzero(kernel.safe_array(speed_bin=self.speed_bin))
        if self.safe.size == 0:
            raise SupsafeError("the kernel is empty: no safe start to draw")
        self.heading_centers = np.array([kernel.heading_center(h) for h in range(kernel.headings)])

    def draw(self, n: int, rng: np.random.Generator) -> np.ndarray:
        k = self.kernel
        bin_width = 2.0 * math.pi / k.headings
        ox, oy, oyaw = k.origin
        c0, s0 = math.cos(oyaw), math.sin(oyaw)
        out = np.empty((0, 7))
        for _ in range(100):
            cells = rng.choice(self.safe, size=max(2 * n, 16))
            i, j, h = np.unravel_index(cells, (k.nx, k.ny, k.headings))
            u = rng.random((cells.size, 3))
            mx, my = (i + u[:, 0]) * k.cell_size, (j + u[:, 1]) * k.cell_size
            x, y = ox + c0 * mx - s0 * my, oy + s0 * mx + c0 * my
            yaw = self.heading_centers[h] + (u[:, 2] - 0.5) * bin_width
            poses = np.column_stack([x, y, yaw, np.zeros(cells.size), np.full(cells.size, self.speed)])
            ok = k.is_safe_many(poses) & ~self.checker.contacts(poses[:, :3])
            states = np.zeros((int(ok.sum()), 7))
            states[:, 0], states[:, 1], states[:, 4], states[:, 3] = x[ok], y[ok], yaw[ok], self.speed
            out = np.vstack([out, states])
            if out.shape[0] >= n:
                return out[:n]
        raise SupsafeError("could not draw safe starts from the kernel (its safe cells fail the footprint check)")


def start_speed(kernel: _core.ViabilityKernel) -> float:
    """Where cars start: the kernel's speed, or a speed kernel's highest level with safe states."""
    p = kernel.params
    if p.speeds < 2:
        return float(p.speed)
    for level in range(p.speeds, 0, -1):
        v = float(p.speed_level(level))
        if kernel.safe_array(speed_bin=kernel.speed_bin(v)).any():
            return v
    return float(p.speed)


def moving_modes_mask(kernel: _core.ViabilityKernel) -> int:
    """Bits of the modes that command a speed above 0 from the stopped speed bin (0 for a constant-speed
    kernel: it has no stopped bin)."""
    if kernel.params.speeds < 2:
        return 0
    return sum(1 << m for m in range(kernel.modes) if kernel.mode_speed(m, 0) > 0.0)


class _RandomAgent:
    """Steering (and speed, when ``choose_speed``) drawn uniformly, held until a new draw (probability
    0.2 a step); without ``choose_speed`` the speed is always ``top``."""

    def __init__(self, cars: int, max_steer: float, top: float, choose_speed: bool, rng: np.random.Generator) -> None:
        self.max_steer, self.top, self.choose_speed, self.rng = max_steer, top, choose_speed, rng
        self.steer = rng.uniform(-max_steer, max_steer, cars)
        self.speed = rng.uniform(0.0, top, cars) if choose_speed else np.full(cars, top)

    def act(self, states: np.ndarray) -> tuple:
        change = self.rng.random(self.steer.size) < 0.2
        n = int(change.sum())
        self.steer[change] = self.rng.uniform(-self.max_steer, self.max_steer, n)
        if self.choose_speed:
            self.speed[change] = self.rng.uniform(0.0, self.top, n)
        return self.steer, self.speed


class _WallSeeker:
    """Full lock towards the nearest occupied cell (the map's, found once with an EDT)."""

    def __init__(self, track_map, max_steer: float, top: float) -> None:
        grid = track_map.grid
        occupied = np.asarray(grid.free_cells) == 0
        _, (jj, ii) = distance_transform_edt(~occupied, return_indices=True)
        r = grid.resolution
        self.target_x, self.target_y = (ii + 0.5) * r, (jj + 0.5) * r  # map frame
        self.origin, self.r, self.max_steer, self.top = grid.origin, r, max_steer, top

    def act(self, states: np.ndarray) -> tuple:
        ox, oy, oyaw = self.origin
        c0, s0 = math.cos(oyaw), math.sin(oyaw)
        dx, dy = states[:, 0] - ox, states[:, 1] - oy
        mx, my = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
        ny, nx = self.target_x.shape
        i = np.clip(np.floor(mx / self.r).astype(np.int64), 0, nx - 1)
        j = np.clip(np.floor(my / self.r).astype(np.int64), 0, ny - 1)
        bearing = np.arctan2(self.target_y[j, i] - my, self.target_x[j, i] - mx) + oyaw
        err = np.angle(np.exp(1j * (bearing - states[:, 4])))
        return np.clip(8.0 * err, -self.max_steer, self.max_steer), np.full(states.shape[0], self.top)


class _SimFleet:
    """``cars`` cars in one simulator (the nominal car, friction scaled)."""

    def __init__(self, track_map, vehicle: _core.VehicleParams, cars: int, seed: int) -> None:
        settings = SimSettings(vehicle=vehicle)
        self.sim = make_simulator(track_map, settings, cars, seed)
        self.cars, self.dt = cars, settings.dt
        self.actions = np.zeros((cars, 2))
        self.info = np.zeros((cars, len(INFO_INDEX)))

    def reset(self, k: int, state: np.ndarray) -> None:
        self.sim.reset(k, state, 0.0)

    def states(self) -> np.ndarray:
        self.sim.info_into(self.info)
        return self.info[:, :7].copy()

    def hold(self, steer: np.ndarray, speed: np.ndarray) -> None:
        self.actions[:, 0], self.actions[:, 1] = steer, speed

    def period_steps(self) -> int:
        return 10

    def physics_step(self) -> np.ndarray:
        """Step once; the (cars, 3) poses after it."""
        self.sim.step(self.actions, 1)
        self.sim.info_into(self.info)
        return self.info[:, [0, 1, 4]]

    def collided(self) -> np.ndarray:
        return self.info[:, INFO_INDEX["collided"]] > 0


class _RealityFleet:
    """One :class:`RealityEnv` per car, stepped through its public ``hold``/``advance``."""

    def __init__(self, track_map, profile: RealityProfile, cars: int, seed: int) -> None:
        self.envs = [RealityEnv(track_map=track_map, profile=profile.with_(seed=seed + k)) for k in range(cars)]
        for k, env in enumerate(self.envs):
            env.reset(seed=seed + k)
        self.cars, self.dt = cars, self.envs[0].settings.dt
        self.jitter = profile.period_jitter_s
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x50AC]))

    def reset(self, k: int, state: np.ndarray) -> None:
        self.envs[k].reset(options={"state": state})

    def states(self) -> np.ndarray:
        return np.array([env.vehicle_state() for env in self.envs])

    def hold(self, steer: np.ndarray, speed: np.ndarray) -> None:
        for env, a, v in zip(self.envs, steer, speed):
            env.hold(a, v)

    def period_steps(self) -> int:
        # The planner period jitters as RealityEnv's own step does (whole physics steps, at least one).
        return max(1, int(round(10 + self.rng.normal(0.0, self.jitter / self.dt)))) if self.jitter > 0 else 10

    def physics_step(self) -> np.ndarray:
        poses = np.empty((self.cars, 3))
        for k, env in enumerate(self.envs):
            env.advance(self.dt)
            s = env.vehicle_state()
            poses[k] = s[0], s[1], s[4]
        return poses

    def collided(self) -> np.ndarray:
        return np.array([env.simulator.status(0).collided for env in self.envs])


def _fleet(track_map, kernel, config: SoakConfig):
    if config.profile == "reality":
        prof = RealityProfile()
        lo, hi = prof.mu_range
        prof = prof.with_(mu_range=(lo * config.mu_scale, hi * config.mu_scale))
        return _RealityFleet(track_map, prof, config.cars, config.seed)
    vehicle = _core.VehicleParams(**kernel.params.vehicle.to_dict())
    vehicle.mu = vehicle.mu * config.mu_scale
    return _SimFleet(track_map, vehicle, config.cars, config.seed)


class _Standstills:
    """Stops, restarts and standstill times of each car (see the module doc), in planner steps."""

    def __init__(self, cars: int, kernel: _core.ViabilityKernel, period: float) -> None:
        self.kernel, self.period = kernel, period
        self.moving_mask = moving_modes_mask(kernel)
        self.since: np.ndarray = np.full(cars, -1, dtype=np.int64)        # step the car came to rest; -1: not stopped
        self.mode_since: np.ndarray = np.full(cars, -1, dtype=np.int64)   # first step of the stop with a moving mode
        self.counts = {"stops": 0, "restarts": 0, "stops_with_moving_mode": 0, "stops_unfinished": 0,
                       "stops_unfinished_with_moving_mode": 0, "stops_asked_slow": 0}
        # Why cars stopped: the supervisor's fallback in the period the car came to rest.
        self.by_fallback: dict = {}
        # An ask below half the slowest moving level is nearer a stop than any moving mode: when the
        # agent's own action fails, the nearest mode is then a stop (0 for a constant-speed kernel).
        p = kernel.params
        self.slow_ask = 0.5 * float(p.speed_level(1)) if p.speeds >= 2 else 0.0
        self.max_stop = self.max_move_off = self.total = 0
        self.unfinished: list = []

    def standing(self) -> np.ndarray:
        return self.since >= 0

    def look_for_moving_mode(self, now: int, states: np.ndarray) -> None:
        """Before the decisions of step ``now``: does the kernel have a moving mode at each standing car?"""
        for k in np.nonzero((self.since >= 0) & (self.mode_since < 0))[0]:
            x, y, steer, v, yaw = states[k, :5]
            if self.kernel.safe_modes(x, y, yaw, steer, v) & self.moving_mask:
                self.mode_since[k] = now

    def came_to_rest(self, k: int, now: int, asked: float, fallback: str) -> None:
        self.since[k], self.mode_since[k] = now, -1
        self.counts["stops"] += 1
        self.counts["stops_asked_slow"] += int(asked < self.slow_ask)
        self.by_fallback[fallback] = self.by_fallback.get(fallback, 0) + 1

    def end(self, k: int, now: int, *, moved: bool, state=None) -> None:
        """Car ``k``'s stop ends at step ``now``: it moved (a restart), or its episode or the soak ended."""
        if self.since[k] < 0:
            return
        stood = int(now - self.since[k])
        self.total += stood
        self.max_stop = max(self.max_stop, stood)
        had_mode = self.mode_since[k] >= 0
        if had_mode:
            self.counts["stops_with_moving_mode"] += 1
            self.max_move_off = max(self.max_move_off, int(now - self.mode_since[k]))
        if moved:
            self.counts["restarts"] += 1
        else:
            self.counts["stops_unfinished"] += 1
            self.counts["stops_unfinished_with_moving_mode"] += int(had_mode)
            if len(self.unfinished) < KEEP_STUCK and state is not None:
                self.unfinished.append({"car": int(k), "stood_s": round(stood * self.period, 3),
                                        "moving_mode": bool(had_mode),
                                        "state": [float(v) for v in state[:5]]})
        self.since[k] = self.mode_since[k] = -1

    def result(self) -> dict:
        return {**self.counts, "max_stop_s": round(self.max_stop * self.period, 3),
                "stopped_s_total": round(self.total * self.period, 3),
                "max_move_off_s": round(self.max_move_off * self.period, 3),
                "stops_by_fallback": dict(sorted(self.by_fallback.items())),
                "unfinished_stops": self.unfinished}


def run_soak(track_map, kernel=None, config: SoakConfig | None = None,
             *, kernel_profile: str = "robust", kernel_params=None, progress=None) -> dict:
    """Soak ``track_map`` (a :class:`~supsafe.track.maps.TrackMap`) under ``kernel`` (a ViabilityKernel
    or a kernel file; default: the cached kernel of ``kernel_params``, or of ``kernel_profile``).

    Returns a dict: ``steps`` (planner steps), ``physics_steps`` (poses checked), ``contacts`` (poses
    touching a wall), ``contact_poses`` (the first few, with car and step), ``sim_collisions`` (the
    simulator's own flag, a cross-check), ``interventions``, ``no_safe_action``, ``episodes``,
    ``wall_s``, ``distance_m`` (driven, all cars), ``laps`` (``distance_m`` over the centerline's
    length) and ``stops_per_lap``; the stops (module doc): ``stops``, ``restarts``, ``max_stop_s``,
    ``stopped_s_total``, ``stops_with_moving_mode``, ``max_move_off_s`` (from the first planner step of
    a stop where the kernel had a moving mode to the end of the period in which the car moved; for
    an unfinished stop, until it ended), ``stops_unfinished``, ``stops_unfinished_with_moving_mode``
    and ``unfinished_stops`` (the first few); ``stops_by_fallback`` (the supervisor's fallback in the
    period each car came to rest: ``nearest_mode``, ``stop``, ...) and ``stops_asked_slow`` (stops
    while the agent asked for less than half the slowest moving level: the stop was then the mode
    nearest its ask); ``speed_modes``, ``top_speed``, ``kernel_mu``,
    ``floor_mu``, ``mean_speed``; and the settings. ``progress(done_steps)`` is called now and then."""
    config = (config or SoakConfig()).validate()
    if kernel is None:
        kernel, _ = get_kernel(track_map, kernel_params, profile=kernel_profile)
    elif not isinstance(kernel, _core.ViabilityKernel):
        kernel = load_kernel(kernel, track_map)
    kernel_obj = kernel
    config = replace(config, cars=min(config.cars, config.steps))
    supervisors = [make_supervisor(track_map, kernel_obj) for _ in range(config.cars)]
    speed_modes = bool(supervisors[0].speed_modes)
    top = float(supervisors[0].speed)
    max_steer = float(supervisors[0].params.pure_pursuit.max_steer)
    period = float(supervisors[0].params.period)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0x50A4]))
    fleet = _fleet(track_map, kernel_obj, config)
    checker = FootprintChecker.for_map(track_map, kernel_obj.params.vehicle)
    starts = KernelStarts(kernel_obj, checker, start_speed(kernel_obj))
    agent = (_RandomAgent(config.cars, max_steer, top, speed_modes, rng) if config.agent == "random"
             else _WallSeeker(track_map, max_steer, top))
    standstills = _Standstills(config.cars, kernel_obj, period)

    counts = {"interventions": 0, "no_safe_action": 0, "episodes": 0, "sim_collisions": 0, "contacts": 0}
    contact_poses: list = []
    age: np.ndarray = np.zeros(config.cars, dtype=np.int64)
    stopping: np.ndarray = np.zeros(config.cars, dtype=bool)
    last_xy = np.zeros((config.cars, 2))
    distance = 0.0
    done = physics = step = 0

    def restart(cars, states=None) -> None:
        for k, state in zip(cars, starts.draw(len(cars), rng)):
            standstills.end(k, step, moved=False, state=None if states is None else states[k])
            fleet.reset(k, state)
            supervisors[k].reset(0.0)
            age[k] = 0
            stopping[k] = False
            last_xy[k] = state[:2]
        counts["episodes"] += len(cars)

    restart(list(range(config.cars)))
    pending: list = []  # (first planner step, (n, cars, 3) poses)
    steer = np.zeros(config.cars)
    cmd_speed = np.zeros(config.cars)
    decided_steer, decided_speed = [0.0] * config.cars, [0.0] * config.cars
    fallbacks = [_core.Fallback.NONE] * config.cars  # each car's decision's fallback (why a car stopped)
    start = time.perf_counter()

    def check() -> None:
        for step0, poses in pending:
            hit = checker.contacts(poses.reshape(-1, 3)).reshape(poses.shape[:2])
            counts["contacts"] += int(hit.sum())
            first = hit.argmax(axis=0)  # each car's first contact in the period
            for k in np.nonzero(hit.any(axis=0))[0]:
                t = first[k]
                if len(contact_poses) < KEEP_CONTACTS:
                    contact_poses.append({"step": step0, "physics_step": int(t), "car": int(k),
                                          "pose": [float(v) for v in poses[t, k]]})
        pending.clear()

    while done < config.steps:
        states = fleet.states()
        proposal, asked = agent.act(states)
        if speed_modes:
            standstills.look_for_moving_mode(step, states)
        if config.supervised:
            # The soak's hot loop: rows, Python floats and counters made once per step, not per car.
            rows, wanted, speeds_asked = list(states), proposal.tolist(), asked.tolist()
            intervened = no_safe = 0
            for k, supervisor in enumerate(supervisors):
                d = supervisor.supervise(rows[k], wanted[k], speeds_asked[k])
                decided_steer[k], decided_speed[k] = d.steer, d.speed
                fallbacks[k] = d.fallback
                status = d.status
                if status == _INTERVENED:
                    intervened += 1
                elif status == _NO_SAFE_ACTION:
                    no_safe += 1
            steer[:], cmd_speed[:] = decided_steer, decided_speed
            counts["interventions"] += intervened
            counts["no_safe_action"] += no_safe
            np.logical_and(cmd_speed == 0.0, asked >= AT_REST, out=stopping)  # a stop the agent did not ask for
        else:
            steer[:], cmd_speed[:] = proposal, asked
        fleet.hold(steer, cmd_speed)
        n = fleet.period_steps()
        poses = np.empty((n, config.cars, 3))
        for t in range(n):
            poses[t] = fleet.physics_step()
        pending.append((done, poses))
        path = np.concatenate([last_xy[None], poses[:, :, :2]])
        distance += float(np.hypot(*np.diff(path, axis=0).transpose(2, 0, 1)).sum())
        last_xy[:] = poses[-1, :, :2]
        physics += n * config.cars
        done += config.cars
        step += 1
        age += 1
        states = fleet.states()
        collided = fleet.collided()
        at_rest = np.abs(states[:, 3]) < AT_REST
        standing = standstills.standing()
        for car in np.nonzero(standing & ~at_rest)[0]:
            standstills.end(int(car), step, moved=True)
        new_stops = np.nonzero(~standing & at_rest & stopping)[0]
        for car in new_stops:
            standstills.came_to_rest(int(car), step, float(asked[car]), FALLBACK_NAMES[fallbacks[car]])
        counts["sim_collisions"] += int(collided.sum())
        # Over a constant-speed kernel a stopped car cannot be certified to move off: restart it elsewhere.
        again = collided | (age >= config.episode_steps)
        if not speed_modes:
            again[new_stops] = True
        again_cars = np.nonzero(again)[0]
        if again_cars.size:
            restart(list(again_cars), states)
        if len(pending) >= CHECK_EVERY:
            check()
            if progress is not None:
                progress(done)
    check()
    states = fleet.states()
    for car in np.nonzero(standstills.standing())[0]:
        standstills.end(int(car), step, moved=False, state=states[car])
    wall = time.perf_counter() - start
    stops = standstills.result()
    if not speed_modes:
        # A stop here always ends the car's episode: it is neither a restart nor an unfinished stop.
        stops["stops_unfinished"] = 0
        stops["unfinished_stops"] = []
    centerline = track_map.centerline
    laps = distance / centerline.length if centerline is not None and centerline.length > 0 else 0.0
    kernel_mu = float(kernel_obj.params.vehicle.mu)
    return {
        "map": track_map.name, **{k: v for k, v in asdict(config).items()},
        "kernel_profile": kernel_obj.params.to_dict()["profile"],
        "speed_modes": speed_modes, "top_speed": top, "kernel_speeds": int(kernel_obj.params.speeds),
        "kernel_mu": kernel_mu, "floor_mu": kernel_mu * config.mu_scale if config.profile == "nominal" else None,
        "steps": done, "physics_steps": physics,
        **counts, **stops, "distance_m": round(distance, 2), "laps": round(laps, 3),
        "stops_per_lap": round(stops["stops"] / laps, 4) if laps > 0 else None,
        "mean_speed": round(distance / (step * period * config.cars), 3) if step else 0.0,
        "contact_poses": contact_poses, "wall_s": wall,
    }
