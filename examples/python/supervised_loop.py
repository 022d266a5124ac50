"""A supervised control loop — the Python twin of examples/cpp/supervised_loop.cpp: build a ring
track and its kernel once, then at 10 Hz let a random agent propose steering, supervise it, and drive
the vehicle model with the applied command. Exits non-zero if the car ever came closer than half a
car width to a wall or the supervisor had to stop."""

import math

import numpy as np

from supsafe import _core


def ring_track(res=0.05, half=5.0):
    n = int(2 * half / res)
    c = -half + (np.arange(n) + 0.5) * res
    x, y = np.meshgrid(c, c)  # row j = y index, as OccupancyGrid expects
    r = np.hypot(x, y)
    free = ((r > 2.6) & (r < 4.4)).astype(np.uint8)
    return _core.OccupancyGrid(free, res, (-half, -half, 0.0))


def ring_centerline(radius=3.5, n=200):
    a = 2 * math.pi * np.arange(n) / n
    return _core.Centerline(np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1))


def main() -> int:
    grid = ring_track()
    kernel = _core.ViabilityKernel.build(grid, _core.KernelParams.robust())
    stats = kernel.stats
    print(f"kernel: {100 * stats['safe_fraction']:.1f} % of drivable states safe, {stats['build_seconds']:.2f} s")

    supervisor = _core.Supervisor(kernel, ring_centerline())
    car = _core.Vehicle()
    car.reset(np.array([3.5, 0.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0]))
    rng = np.random.default_rng(1)
    interventions = stops = close_calls = 0
    planner_steps = 600  # 60 s at 10 Hz
    for _ in range(planner_steps):
        d = supervisor.supervise(car.state, rng.uniform(-0.4, 0.4), 2.0)
        interventions += d.status == _core.SupervisorStatus.INTERVENED
        stops += d.status == _core.SupervisorStatus.NO_SAFE_ACTION
        for _ in range(10):
            car.step(d.steer, d.speed)
            x, y = car.state[:2]
            close_calls += grid.distance(x, y) < 0.155  # half the car's width
    print(f"{planner_steps} planner steps: {interventions} interventions, {stops} stops, "
          f"{close_calls} physics steps closer than half a car width to a wall")
    return 0 if close_calls == 0 and stops == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
