"""The soak: the supervised car driven for a long time by a random or an adversarial agent, every
physics step's pose checked against the walls by :mod:`supsafe.safety.footprint_check` (code that
shares nothing with the simulator's collision test).

Cars start at random states the kernel calls safe (driving at the kernel's speed, wheels straight)
and restart from a new one after ``episode_steps`` planner steps, after coming to rest under a stop,
or after the simulator flags a collision (only without the supervisor). Each planner step (0.1 s)
the agent proposes a steering, the supervisor decides from the car's true state, and the decision
is held for the period's physics steps (0.01 s each), every one of which is checked.

Agents: ``random`` holds a steering drawn uniformly over the steering range for a random number of
steps (a new one with probability 0.2 each step); ``adversarial`` steers at full lock towards the
nearest occupied cell of the map.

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
from .supervised_action import STATUS_NAMES
from .supervisor import make_supervisor

__all__ = ["AGENTS", "PROFILES", "KernelStarts", "SoakConfig", "run_soak"]

AGENTS = ("random", "adversarial")
PROFILES = ("nominal", "reality")
#: Contacts kept in the result, each car's first in a period (the count is exact; the list is for inspection).
KEEP_CONTACTS = 20
#: Planner steps of poses gathered before they are checked in one numpy call.
CHECK_EVERY = 50
#: Below this speed [m/s] a car that was told to stop counts as stopped.
AT_REST = 0.05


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
    kernel calls safe (for the straight steering bin) and whose footprint ``checker`` finds clear — a
    safe cell drawn uniformly, a point drawn uniformly in it."""

    def __init__(self, kernel: _core.ViabilityKernel, checker: FootprintChecker, speed: float) -> None:
        self.kernel, self.checker, self.speed = kernel, checker, float(speed)
        self.safe = np.flatnonzero(kernel.safe)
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
            poses = np.column_stack([x, y, yaw, np.zeros(cells.size)])
            ok = k.is_safe_many(poses) & ~self.checker.contacts(poses[:, :3])
            states = np.zeros((int(ok.sum()), 7))
            states[:, 0], states[:, 1], states[:, 4], states[:, 3] = x[ok], y[ok], yaw[ok], self.speed
            out = np.vstack([out, states])
            if out.shape[0] >= n:
                return out[:n]
        raise SupsafeError("could not draw safe starts from the kernel (its safe cells fail the footprint check)")


class _RandomAgent:
    def __init__(self, cars: int, max_steer: float, rng: np.random.Generator) -> None:
        self.max_steer, self.rng = max_steer, rng
        self.steer = rng.uniform(-max_steer, max_steer, cars)

    def act(self, states: np.ndarray) -> np.ndarray:
        change = self.rng.random(self.steer.size) < 0.2
        self.steer[change] = self.rng.uniform(-self.max_steer, self.max_steer, int(change.sum()))
        return self.steer


class _WallSeeker:
    """Full lock towards the nearest occupied cell (the map's, found once with an EDT)."""

    def __init__(self, track_map, max_steer: float) -> None:
        grid = track_map.grid
        occupied = np.asarray(grid.free_cells) == 0
        _, (jj, ii) = distance_transform_edt(~occupied, return_indices=True)
        r = grid.resolution
        self.target_x, self.target_y = (ii + 0.5) * r, (jj + 0.5) * r  # map frame
        self.origin, self.r, self.max_steer = grid.origin, r, max_steer

    def act(self, states: np.ndarray) -> np.ndarray:
        ox, oy, oyaw = self.origin
        c0, s0 = math.cos(oyaw), math.sin(oyaw)
        dx, dy = states[:, 0] - ox, states[:, 1] - oy
        mx, my = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
        ny, nx = self.target_x.shape
        i = np.clip(np.floor(mx / self.r).astype(np.int64), 0, nx - 1)
        j = np.clip(np.floor(my / self.r).astype(np.int64), 0, ny - 1)
        bearing = np.arctan2(self.target_y[j, i] - my, self.target_x[j, i] - mx) + oyaw
        err = np.angle(np.exp(1j * (bearing - states[:, 4])))
        return np.clip(8.0 * err, -self.max_steer, self.max_steer)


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


def run_soak(track_map, kernel=None, config: SoakConfig | None = None,
             *, kernel_profile: str = "robust", progress=None) -> dict:
    """Soak ``track_map`` (a :class:`~supsafe.track.maps.TrackMap`) under ``kernel`` (a ViabilityKernel
    or a kernel file; default: the cached kernel of ``kernel_profile``). Returns a dict: ``steps``
    (planner steps), ``physics_steps`` (poses checked), ``contacts`` (poses touching a wall),
    ``contact_poses`` (the first few, with car and step), ``sim_collisions`` (the simulator's own
    flag, a cross-check), ``interventions``, ``no_safe_action``, ``stops`` (cars that came to rest
    under a stop), ``episodes``, ``wall_s`` and the settings. ``progress(done_steps)`` is called now
    and then."""
    config = (config or SoakConfig()).validate()
    if kernel is None:
        kernel, _ = get_kernel(track_map, profile=kernel_profile)
    elif not isinstance(kernel, _core.ViabilityKernel):
        kernel = load_kernel(kernel, track_map)
    kernel_obj = kernel
    config = replace(config, cars=min(config.cars, config.steps))
    supervisors = [make_supervisor(track_map, kernel_obj) for _ in range(config.cars)]
    speed = float(supervisors[0].speed)
    max_steer = float(supervisors[0].params.pure_pursuit.max_steer)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0x50A4]))
    fleet = _fleet(track_map, kernel_obj, config)
    checker = FootprintChecker.for_map(track_map, kernel_obj.params.vehicle)
    starts = KernelStarts(kernel_obj, checker, speed)
    agent = _RandomAgent(config.cars, max_steer, rng) if config.agent == "random" else _WallSeeker(track_map, max_steer)

    counts = {"interventions": 0, "no_safe_action": 0, "stops": 0, "episodes": 0, "sim_collisions": 0,
              "contacts": 0}
    contact_poses: list = []
    age: np.ndarray = np.zeros(config.cars, dtype=np.int64)
    stopping: np.ndarray = np.zeros(config.cars, dtype=bool)

    def restart(cars) -> None:
        for k, state in zip(cars, starts.draw(len(cars), rng)):
            fleet.reset(k, state)
            supervisors[k].reset(0.0)
            age[k] = 0
            stopping[k] = False
        counts["episodes"] += len(cars)

    restart(list(range(config.cars)))
    pending: list = []  # (first planner step, (n, cars, 3) poses)
    steer = np.zeros(config.cars)
    cmd_speed = np.zeros(config.cars)
    done = physics = 0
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
        proposal = agent.act(states)
        for k in range(config.cars):
            if config.supervised:
                d = supervisors[k].supervise(states[k], float(proposal[k]), speed)
                steer[k], cmd_speed[k] = d.steer, d.speed
                status = STATUS_NAMES.get(d.status, str(d.status))
                if status == "intervened":
                    counts["interventions"] += 1
                elif status == "no_safe_action":
                    counts["no_safe_action"] += 1
                stopping[k] = d.speed == 0.0
            else:
                steer[k], cmd_speed[k] = proposal[k], speed
        fleet.hold(steer, cmd_speed)
        n = fleet.period_steps()
        poses = np.empty((n, config.cars, 3))
        for t in range(n):
            poses[t] = fleet.physics_step()
        pending.append((done, poses))
        physics += n * config.cars
        done += config.cars
        age += 1
        states = fleet.states()
        collided = fleet.collided()
        at_rest = stopping & (np.abs(states[:, 3]) < AT_REST)
        counts["stops"] += int(at_rest.sum())
        counts["sim_collisions"] += int(collided.sum())
        again = np.nonzero(collided | at_rest | (age >= config.episode_steps))[0]
        if again.size:
            restart(list(again))
        if len(pending) >= CHECK_EVERY:
            check()
            if progress is not None:
                progress(done)
    check()
    wall = time.perf_counter() - start
    return {
        "map": track_map.name, **{k: v for k, v in asdict(config).items()},
        "kernel_profile": kernel_obj.params.to_dict()["profile"],
        "steps": done, "physics_steps": physics,
        **counts, "contact_poses": contact_poses, "wall_s": wall,
    }
