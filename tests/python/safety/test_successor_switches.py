"""The successor table covers every start steering of a bin, also across the bang-bang actuator's
switches (issue 12).

The steering moves in whole steps of sv·dt and chatters round the command once it gets there; which
phase it chatters in jumps with the start steering, so a transition's outcome is not smooth in it.
Sampled at a few start steerings per bin, a 0.3 s transition's heading change from steering 0.241
(bin 0.225-0.275, command 0.4) came out 3 mrad below both its sampled neighbours', outside the
table's successor set, and the audit found the state with no safe mode (361 heading bins, where a
bin is 17 mrad). Here every start is rolled through the real vehicle model and its end looked up in
the table: it must be one of its entry's successors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from supsafe import _core
from supsafe.safety.kernel import build_kernel, kernel_params
from supsafe.sim.vehicle import _make_vehicle


@pytest.fixture(scope="module")
def fine_kernel():
    """A kernel of fine headings at 1 m/s on a free 2.4 m square (the table does not depend on the
    map; the square only has to hold the starts and their ends)."""
    free = np.ones((48, 48), dtype=np.uint8)
    free[:2] = free[-2:] = 0
    free[:, :2] = free[:, -2:] = 0
    grid = _core.OccupancyGrid(free, 0.05, (0.0, 0.0, 0.0))
    params = kernel_params("robust", speed=1.0, modes=17, headings=361, cells_per_metre=80.0)
    kernel = build_kernel(grid, params=params, threads=2)
    return kernel, kernel.successor_table()


def _settled(steer: float, speed: float) -> np.ndarray:
    """The state of a car that has held ``steer`` at ``speed`` for long (the table's history of rate 0)."""
    car = _make_vehicle("RK4", None, 0.01, 2)
    car.reset(np.array([0.0, 0.0, steer, speed, 0.0, 0.0, 0.0]), steer)  # the FIFO holds it too
    return car.rollout(np.tile([steer, speed], (400, 1)))[-1].copy()


def _lands_in_the_table(kernel, table, start: np.ndarray, fifo, mode: int) -> bool:
    p = kernel.params
    car = _make_vehicle("RK4", None, p.dt, p.steer_delay_steps)
    car.reset(start, np.asarray(fifo, dtype=float))
    end = car.rollout(np.tile([kernel.mode_steer(mode), p.speed], (int(round(p.transition_time / p.dt)), 1)))[-1]
    i, j, h, s = kernel.locate(start[0], start[1], start[4], start[2])[:4]
    bw = 2.0 * math.pi / kernel.headings
    offset = math.remainder(start[4] - h * bw, 2.0 * math.pi) + 0.5 * bw
    u = min(max(int(math.floor(offset / bw * p.heading_splits)), 0), p.heading_splits - 1)
    e = ((h * kernel.steer_bins + s) * p.heading_splits + u) * kernel.modes + mode
    ends = table["endpoints"][table["endpoint_start"][e]:table["endpoint_start"][e + 1]]
    i2, j2, h2, s2 = kernel.locate(end[0], end[1], end[4], end[2])[:4]
    return bool(((ends[:, 0] == i2 - i) & (ends[:, 1] == j2 - j) & (ends[:, 2] == h2) & (ends[:, 3] == s2)).any())


def test_the_start_that_fell_between_two_chatter_phases_lands_in_its_successors(fine_kernel):
    fine_kernel, table = fine_kernel
    state = _settled(0.24121, 1.0)
    # near the lower edge of heading bin 325 (map frame), in a cell away from the walls
    state[0], state[1], state[4] = 1.2 + 0.3 / 80, 1.2 + 0.6 / 80, 325 * 2 * math.pi / 361 - 0.0083
    assert _lands_in_the_table(fine_kernel, table, state, (-0.00946, 0.03839), mode=16)


def test_every_start_steering_of_a_bin_lands_in_its_successors(fine_kernel):
    fine_kernel, table = fine_kernel
    rng = np.random.default_rng(3)
    centres = [fine_kernel.mode_steer(m) for m in range(fine_kernel.modes)]
    missed = []
    for _ in range(600):
        s = int(rng.integers(0, fine_kernel.steer_bins))
        lo = -0.4189 if s == 0 else 0.5 * (centres[s - 1] + centres[s])
        hi = 0.4189 if s == fine_kernel.steer_bins - 1 else 0.5 * (centres[s] + centres[s + 1])
        steer = float(rng.uniform(lo, hi))
        mode = int(rng.integers(max(0, s - 4), min(fine_kernel.modes, s + 5)))
        state = _settled(steer, 1.0)
        state[0], state[1] = 1.2 + rng.uniform(0, 1) / 80, 1.2 + rng.uniform(0, 1) / 80
        state[4] = float(rng.uniform(0, 2 * math.pi))
        fifo = rng.uniform(-0.4, 0.4, size=2)
        if not _lands_in_the_table(fine_kernel, table, state, fifo, mode):
            missed.append((steer, mode, state[4], tuple(fifo)))
    assert missed == []
