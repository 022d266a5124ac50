"""Is a track drivable at all? Pure pursuit at a constant speed, every physics step's pose checked
against the map with the car's rectangle grown by a margin (issue 12: a kernel that comes out empty
on a track pure pursuit drives is the discretisation's fault, not the track's).

    PYTHONPATH=python:build/python python3 benchmarks/pure_pursuit_clearance.py MAP
        [--speed 1.0] [--lookahead 0.5] [--laps 2] [--margins 0 0.025 0.05 0.075 0.1 0.15]

MAP is a map yaml with a centerline (or a shipped map name). Prints, per margin [m] added on every
side of the car, how many of the poses touch a wall; the largest margin with none is the clearance
pure pursuit keeps. The simulator is the project's (the model the kernel assumes); the check is
`supsafe.safety.footprint_check.FootprintChecker`, independent of the kernel.
"""

from __future__ import annotations

import argparse

import numpy as np

from supsafe._core import PurePursuit, PurePursuitParams
from supsafe.safety.footprint_check import FootprintChecker
from supsafe.sim.simulator import SimSettings, make_simulator
from supsafe.track.maps import load_map


def drive(track, speed: float, lookahead: float, laps: float) -> np.ndarray:
    """Poses (x, y, yaw) of every physics step of pure pursuit from the start pose at ``speed``."""
    sim = make_simulator(track)
    pure_pursuit = PurePursuit(track.centerline, PurePursuitParams(lookahead=lookahead))
    x, y, yaw = track.start_pose
    sim.reset(0, np.array([x, y, 0.0, speed, yaw, 0.0, 0.0]))
    substeps = 10  # a 10 Hz planner over 0.01 s physics steps
    poses = []
    for _ in range(int(laps * track.centerline.length / speed / 0.1)):
        s = np.asarray(sim.state(0))
        steer = pure_pursuit.steer(s[0], s[1], s[4])
        for _ in range(substeps):
            sim.step(np.array([[steer, speed]]), 1)
            s = np.asarray(sim.state(0))
            poses.append((s[0], s[1], s[4]))
    return np.array(poses)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("map")
    parser.add_argument("--speed", type=float, default=1.0)
    parser.add_argument("--lookahead", type=float, default=0.5)
    parser.add_argument("--laps", type=float, default=2.0)
    parser.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.025, 0.05, 0.075, 0.1, 0.15])
    args = parser.parse_args(argv)
    track = load_map(args.map, require_centerline=True)
    poses = drive(track, args.speed, args.lookahead, args.laps)
    vehicle = SimSettings().vehicle_params()
    grid = track.grid
    clear = None
    for margin in sorted(args.margins):
        checker = FootprintChecker(np.array(grid.free_cells), grid.resolution, grid.origin,
                                   vehicle.length + 2 * margin, vehicle.width + 2 * margin)
        touching = int(checker.contacts(poses).sum())
        if touching == 0:
            clear = margin
        print(f"margin {margin:.3f} m: {touching} of {len(poses)} poses touch a wall")
    print(f"{track.name}: pure pursuit at {args.speed:g} m/s (lookahead {args.lookahead:g} m) keeps "
          + ("no margin clear" if clear is None else f"{clear:g} m clear of the walls"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
