"""`supsafe soak`: drive the supervised car for a long time and check every physics step's pose
against the walls independently of the simulator (:mod:`supsafe.safety.soak`). With ``--max-speed``
(or a ``--kernel`` file of speed modes) the agents choose their speed too and the soak reports the
stops and how soon the car moved off again. Exit status 1 when a supervised car touched a wall."""

from __future__ import annotations

import argparse
import json
import math

from ..errors import SupsafeError
from ..rl.train_config import speed_kernel_params
from ..safety.kernel import kernel_params
from ..safety.soak import AGENTS, PROFILES, SoakConfig, run_soak
from ..track.maps import load_map
from .format import count, seconds
from .options import (
    add_despeckle,
    add_extract_centerline,
    add_json,
    add_kernel_options,
    add_map,
    add_modes,
    add_seed,
    add_speed_options,
    add_steps,
    despeckle_option,
    extract_centerline_if_asked,
    int_option,
    kernel_max_speed,
    load_kernel_option,
    modes_option,
    refuse_modes_with_kernel_file,
    speed_options,
)

DEFAULTS = SoakConfig()


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "soak", help="drive the supervised car for a long time and count wall contacts",
        description="The supervised car driven by a random agent, or an adversarial one steering at the nearest "
                    "wall, from random starts inside the kernel; every 0.01 s pose is checked against the map with "
                    "the car's rectangle by code independent of the simulator's collision test. With --max-speed "
                    "(or a --kernel file of speed modes) the agents choose their speed too (random: uniform in "
                    "[0, top]; adversarial: the top speed), a car stopped by the supervisor stays where it "
                    "stopped, and the report says how soon it moved off again. Exit status 1 when a supervised "
                    "car touched a wall.")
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
                        help="simulated friction over the kernel model's (its --mu); the kernel keeps its model "
                             "(default: %(default)s)")
    parser.add_argument("--cars", default=str(DEFAULTS.cars), metavar="N",
                        help="cars driven side by side (default: %(default)s)")
    parser.add_argument("--no-supervisor", action="store_true",
                        help="let the agent drive alone (shows that the contact check finds contacts)")
    add_kernel_options(parser)
    add_speed_options(parser, default_text="a constant-speed kernel; with a --kernel of speed modes: its top speed")
    add_modes(parser, default_text="the profile's; robust at constant speed: the ones chosen for the map")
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
    max_speed, speeds, mu = speed_options(args)
    modes = modes_option(args)
    refuse_modes_with_kernel_file(args.kernel, modes)
    if max_speed is not None and args.kernel_profile not in (None, "robust"):
        raise SupsafeError("--max-speed needs the robust kernel profile (the paper profile has no speed modes)")
    track_map = load_map(args.map, despeckle=despeckle_option(args), require_centerline=True)
    params = None
    if args.kernel:
        if speeds is not None or mu is not None:
            raise SupsafeError("--speeds and --mu build a kernel: not with --kernel FILE (its file records them)")
        kernel = load_kernel_option(args.kernel, track_map, None)
        kernel_max_speed(args.kernel, kernel, max_speed)
    else:
        kernel = None
        if max_speed is not None:
            params = speed_kernel_params(max_speed, speeds, mu, modes=modes)
        elif modes is not None:
            params = kernel_params(args.kernel_profile or "robust", modes=modes)
    config = SoakConfig(steps=steps, agent=args.agent, profile=args.sim_profile, mu_scale=args.mu_scale, seed=seed,
                        cars=cars, supervised=not args.no_supervisor)
    result = run_soak(track_map, kernel, config, kernel_profile=args.kernel_profile, kernel_params=params)
    if args.json:
        print(json.dumps(result))
    else:
        who = "supervised" if config.supervised else "unsupervised"
        print(f"{track_map.name}: {count(result['steps'], 'step')} ({count(result['physics_steps'], 'pose')} "
              f"checked), {who}, {args.agent} agent, {args.sim_profile} profile, friction x{args.mu_scale:g}")
        print(f"  contacts {result['contacts']:,}  interventions {result['interventions']:,}  "
              f"no safe action {result['no_safe_action']:,}  stops {result['stops']:,}  "
              f"episodes {result['episodes']:,}  in {seconds(result['wall_s'])}")
        if result["speed_modes"]:
            print(f"  speed kernel to {result['top_speed']:g} m/s (mu {result['kernel_mu']:g}): mean speed "
                  f"{result['mean_speed']:.2f} m/s, {result['laps']:.1f} laps, restarts {result['restarts']:,}, "
                  f"longest stop {result['max_stop_s']:g} s, stopped {result['stopped_s_total']:g} s in all; "
                  f"{result['stops_with_moving_mode']:,} stops with a moving mode, moved off within "
                  f"{result['max_move_off_s']:g} s; {result['stops_unfinished']:,} still standing at the end")
        for c in result["contact_poses"][:5]:
            x, y, yaw = c["pose"]
            print(f"  contact: car {c['car']} at step {c['step']}: x {x:.3f} y {y:.3f} yaw {yaw:.3f}")
    return 1 if config.supervised and result["contacts"] else 0
