"""`supsafe soak`: drive the supervised car for a long time and check every physics step's pose
against the walls independently of the simulator (:mod:`supsafe.safety.soak`). Exit status 1 when
a supervised car touched a wall."""

from __future__ import annotations

import argparse
import json
import math

from ..errors import SupsafeError
from ..safety.soak import AGENTS, PROFILES, SoakConfig, run_soak
from ..track.maps import load_map
from .format import count, seconds
from .options import (
    add_despeckle,
    add_extract_centerline,
    add_json,
    add_kernel_options,
    add_map,
    add_seed,
    add_steps,
    despeckle_option,
    extract_centerline_if_asked,
    int_option,
    load_kernel_option,
)

DEFAULTS = SoakConfig()


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "soak", help="drive the supervised car for a long time and count wall contacts",
        description="The supervised car driven by a random agent, or an adversarial one steering at the nearest "
                    "wall, from random starts inside the kernel; every 0.01 s pose is checked against the map with "
                    "the car's rectangle by code independent of the simulator's collision test. Exit status 1 when "
                    "a supervised car touched a wall.")
    add_map(parser, required=True)
    add_extract_centerline(parser)
    add_despeckle(parser)
    add_steps(parser, "planner steps (0.1 s each), all cars together", default=str(DEFAULTS.steps))
    parser.add_argument("--agent", choices=AGENTS, default=DEFAULTS.agent,
                        help="random steering, or full lock at the nearest wall (default: %(default)s)")
    # Not --profile: in this CLI that is the old spelling of --kernel-profile.
    parser.add_argument("--sim-profile", choices=PROFILES, default=DEFAULTS.profile,
                        help="the simulator's car, or the emulated reality gap (default: %(default)s)")
    parser.add_argument("--mu-scale", type=float, default=DEFAULTS.mu_scale, metavar="F",
                        help="simulated friction over the kernel model's; the kernel keeps its model "
                             "(default: %(default)s)")
    parser.add_argument("--cars", default=str(DEFAULTS.cars), metavar="N",
                        help="cars driven side by side (default: %(default)s)")
    parser.add_argument("--no-supervisor", action="store_true",
                        help="let the agent drive alone (shows that the contact check finds contacts)")
    add_kernel_options(parser)
    add_seed(parser)
    add_json(parser)
    parser.set_defaults(func=_soak)


def _soak(args: argparse.Namespace) -> int:
    steps = int_option("steps", args.steps)
    cars = int_option("cars", args.cars)
    seed = int_option("seed", args.seed, minimum=0)
    if not (math.isfinite(args.mu_scale) and args.mu_scale > 0):
        raise SupsafeError(f"--mu-scale must be a positive number, got {args.mu_scale}")
    extract_centerline_if_asked(args, args.map)
    track_map = load_map(args.map, despeckle=despeckle_option(args), require_centerline=True)
    kernel = load_kernel_option(args.kernel, track_map, None) if args.kernel else None
    config = SoakConfig(steps=steps, agent=args.agent, profile=args.sim_profile, mu_scale=args.mu_scale, seed=seed,
                        cars=cars, supervised=not args.no_supervisor)
    result = run_soak(track_map, kernel, config, kernel_profile=args.kernel_profile)
    if args.json:
        print(json.dumps(result))
    else:
        who = "supervised" if config.supervised else "unsupervised"
        print(f"{track_map.name}: {count(result['steps'], 'step')} ({count(result['physics_steps'], 'pose')} "
              f"checked), {who}, {args.agent} agent, {args.sim_profile} profile, friction x{args.mu_scale:g}")
        print(f"  contacts {result['contacts']:,}  interventions {result['interventions']:,}  "
              f"no safe action {result['no_safe_action']:,}  stops {result['stops']:,}  "
              f"episodes {result['episodes']:,}  in {seconds(result['wall_s'])}")
        for c in result["contact_poses"][:5]:
            x, y, yaw = c["pose"]
            print(f"  contact: car {c['car']} at step {c['step']}: x {x:.3f} y {y:.3f} yaw {yaw:.3f}")
    return 1 if config.supervised and result["contacts"] else 0
