"""`supsafe sim replay`: run recorded (steer, speed) commands through the simulator, write the states.

The parity tests against f1tenth_gym call the same function (:func:`supsafe.sim.simulator.replay`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..errors import SupsafeError
from .options import add_despeckle, add_force, add_map, add_out, despeckle_option, refuse_to_replace

STATE_HEADER = "x,y,delta,v,yaw,yaw_rate,slip"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sim", help="run the simulator from the command line")
    cmds = parser.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    cmds.required = True

    rp = cmds.add_parser(
        "replay",
        help="apply one (steer, speed) row per 0.01 s physics step and write the state after each",
        description="Open-loop replay from a pose at rest. Output columns: " + STATE_HEADER + ".",
    )
    add_map(rp, positional=True)
    rp.add_argument("--actions", required=True, metavar="FILE.csv",
                    help="one 'steer,speed' row per physics step [rad, m/s]; an optional header line")
    rp.add_argument("--pose", required=True, nargs=3, type=float, metavar=("X", "Y", "YAW"), help="start pose")
    rp.add_argument("--integrator", choices=("RK4", "Euler"), default="RK4",
                    help="integrator of the vehicle model (default: %(default)s)")
    rp.add_argument("--gym-compat", action="store_true",
                    help="f1tenth_gym's quirks: reset's zero-action step, TTC collision rule and its state "
                         "zeroing, quantised beam angles, pixel > 128 map binarisation")
    add_despeckle(rp)
    add_out(rp, "states csv to write", metavar="STATES.csv")
    rp.add_argument("--scans-every", type=int, default=0, metavar="K",
                    help="keep the full scan after steps 0, K, 2K, ... (needs --scans-out)")
    rp.add_argument("--scans-out", metavar="FILE.npz",
                    help="npz with 'scans' [n, beams], 'scan_step' [n] and 'collision' [N]")
    add_force(rp)
    rp.set_defaults(func=_replay)


def read_actions(path: Path) -> np.ndarray:
    """(N, 2) float64 from a csv of steer,speed rows; '#' comments and one header line allowed."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise SupsafeError(f"{path}: actions csv not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SupsafeError(f"{path}: cannot read actions csv: {exc}") from None
    rows = []
    first = True
    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")]
        header_allowed, first = first, False
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if header_allowed:
                continue  # a header line such as "steer,speed"
            raise SupsafeError(f"{path}:{lineno}: expected two numbers 'steer,speed', got {raw.strip()!r}") from None
        if len(values) != 2:
            raise SupsafeError(f"{path}:{lineno}: expected 2 columns (steer, speed), got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise SupsafeError(f"{path}:{lineno}: non-finite value in {raw.strip()!r}")
        rows.append(values)
    if not rows:
        raise SupsafeError(f"{path}: no action rows")
    return np.array(rows, dtype=np.float64)


def _replay(args: argparse.Namespace) -> int:
    from ..sim.simulator import replay
    from ..track.maps import load_map

    if args.scans_every < 0:
        raise SupsafeError("--scans-every must be >= 0")
    if bool(args.scans_every) != bool(args.scans_out):
        raise SupsafeError("--scans-every K and --scans-out FILE.npz go together")
    actions = read_actions(Path(args.actions))
    for path in (args.out, args.scans_out):
        refuse_to_replace(path, args.force)
    track = load_map(args.map, binarize="gym" if args.gym_compat else "yaml", despeckle=despeckle_option(args))
    result = replay(track, actions, args.pose, integrator=args.integrator, gym_compat=args.gym_compat,
                    scans_every=args.scans_every)
    out = Path(args.out)
    try:
        np.savetxt(out, result.states, fmt="%.17g", delimiter=",", header=STATE_HEADER, comments="")
        if args.scans_out:
            np.savez_compressed(args.scans_out, scans=result.scans, scan_step=result.scan_step,
                                collision=result.collision)
    except OSError as exc:
        raise SupsafeError(f"cannot write output: {exc}") from None
    first = np.flatnonzero(result.collision)
    note = f", first collision after step {first[0]}" if first.size else ", no collision"
    scans = f" and {args.scans_out} ({len(result.scans)} scans)" if result.scans is not None else ""
    print(f"wrote {out} ({len(result.states)} states{note}){scans}")
    return 0
