"""Small stand-ins for the simulator and the supervisor, for tests of the training machinery that
must not depend on the real simulator's behaviour (wrapper semantics, logging, resume, metrics).

FakeCorridorEnv: a kinematic car in a straight corridor |y| < 1 m, folded into laps of LAP_LENGTH
metres along x. It speaks the interface supsafe.sim.wrappers expects of supsafe's environment.
FakeSupervisor: rejects any steering whose short look-ahead leaves |y| < 0.5 m and substitutes a
steering back to the middle; a NaN action gives NO_SAFE_ACTION and a stop, like the C++ one."""

from __future__ import annotations

import math
from types import SimpleNamespace

import gymnasium as gym
import numpy as np

from supsafe import _core
from supsafe.sim.drive_command import DriveCommand

LAP_LENGTH = 20.0
HALF_WIDTH = 1.0
WHEELBASE = 1.0


class _Line:
    """A straight 'centerline' of LAP_LENGTH metres along x."""

    length = LAP_LENGTH

    def point_at(self, s):
        return (float(s) % LAP_LENGTH, 0.0)

    def heading_at(self, s):
        return 0.0

    def project(self, x, y):
        return (float(x) % LAP_LENGTH, float(y), 0)


class FakeCorridorEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, speed: float = 2.0) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.max_steer = 0.4
        self.speed = speed
        self.period = 0.1
        self.track_map = SimpleNamespace(name="fake", centerline=_Line())
        self.resets = 0
        self._set(0.0, 0.0, 0.0)

    def _set(self, x, y, yaw, v=None):
        self.x0 = x
        self.x, self.y, self.yaw = x, y, yaw
        self.v = self.speed if v is None else v
        self.steer = 0.0
        self.time = 0.0
        self.collided = False

    # interface used by supsafe.sim.wrappers
    def vehicle_state(self):
        return np.array([self.x, self.y, self.steer, self.v, self.yaw, 0.0, 0.0])

    def get_state(self):
        return {"s": [self.x0, self.x, self.y, self.yaw, self.v, self.steer, self.time, self.collided]}

    def set_state(self, state):
        self.x0, self.x, self.y, self.yaw, self.v, self.steer, self.time, self.collided = state["s"]

    def _obs(self):
        return np.array([self.y, self.yaw, self.steer], dtype=np.float32)

    def _info(self):
        progress = self.x - self.x0
        return {
            "pose": (self.x, self.y, self.yaw),
            "progress": progress,
            "laps": int(progress // LAP_LENGTH),
            "collision": self.collided,
            "speed": self.v,
            "lap_time": self.time,
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets += 1
        options = options or {}
        x, y, yaw = options.get("pose", (0.0, 0.0, 0.0))
        self._set(x, y, yaw, options.get("speed"))
        return self._obs(), self._info()

    def step_command(self, steer, speed):
        self.steer = float(np.clip(steer, -self.max_steer, self.max_steer))
        self.v = float(speed)
        self.yaw += self.v / WHEELBASE * math.tan(self.steer) * self.period
        self.x += self.v * math.cos(self.yaw) * self.period
        self.y += self.v * math.sin(self.yaw) * self.period
        self.time += self.period
        self.collided = abs(self.y) > HALF_WIDTH
        return self._obs(), 0.0, self.collided, False, self._info()

    def step(self, action):
        if isinstance(action, DriveCommand):
            return self.step_command(action.steer, action.speed)
        a = float(np.asarray(action).reshape(-1)[0])
        return self.step_command(a * self.max_steer, self.speed)


class FakeSupervisor:
    speed = 2.0  # the speed it certifies

    def __init__(self) -> None:
        self.pending_steer = 0.0
        self.calls = 0

    def reset(self, pending_steer=0.0):
        self.pending_steer = pending_steer

    @staticmethod
    def _lookahead(state, steer):
        x, y, _, v, yaw = state[:5]
        for _ in range(3):
            yaw += v / WHEELBASE * math.tan(steer) * 0.1
            y += v * math.sin(yaw) * 0.1
        return y, yaw

    def supervise(self, state, steer, speed):
        self.calls += 1
        if not (np.all(np.isfinite(state)) and math.isfinite(steer)):
            return SimpleNamespace(steer=0.0, speed=0.0, status=_core.SupervisorStatus.NO_SAFE_ACTION,
                                   fallback=_core.Fallback.STOP, mode=-1, intervened=True)
        y, yaw = self._lookahead(state, steer)
        if abs(y) < 0.5 and abs(yaw) < 0.6:
            self.pending_steer = steer
            return SimpleNamespace(steer=steer, speed=speed, status=_core.SupervisorStatus.SAFE,
                                   fallback=_core.Fallback.NONE, mode=-1, intervened=False)
        safe = float(np.clip(-0.8 * state[1] - 1.2 * state[4], -0.4, 0.4))
        self.pending_steer = safe
        return SimpleNamespace(steer=safe, speed=speed, status=_core.SupervisorStatus.INTERVENED,
                               fallback=_core.Fallback.PURE_PURSUIT, mode=-1, intervened=True)


class UnsafeBefore(FakeSupervisor):
    """No safe action (a stop) while the car is before x = ``start``; FakeSupervisor's rule after."""

    def __init__(self, start=1.0):
        super().__init__()
        self.start = start

    def supervise(self, state, steer, speed):
        if np.all(np.isfinite(state)) and state[0] < self.start:
            self.calls += 1
            return SimpleNamespace(steer=0.0, speed=0.0, status=_core.SupervisorStatus.NO_SAFE_ACTION,
                                   fallback=_core.Fallback.STOP, mode=-1, intervened=True)
        return super().supervise(state, steer, speed)
