"""`supsafe map ...`: generate a track, list the shipped maps, describe a map."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from . import format as fmt
from .options import (
    SEED_HELP,
    add_despeckle,
    add_force,
    add_json,
    add_map,
    add_out,
    despeckle_option,
    refuse_to_replace,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("map", help="generate, list and inspect track maps")
    cmds = parser.add_subparsers(dest="map_command", metavar="SUBCOMMAND")
    cmds.required = True

    gen = cmds.add_parser(
        "generate",
        help="generate a random closed track (yaml + png + centerline csv)",
        description="Writes a smooth random loop as DIR/NAME.yaml, DIR/NAME.png and DIR/NAME_centerline.csv.",
    )
    gen.add_argument("--length", type=float, required=True, metavar="M", help="centerline length [m]")
    gen.add_argument("--width", type=float, required=True, metavar="M", help="corridor width [m]")
    gen.add_argument("--seed", type=int, required=True, metavar="N", help=SEED_HELP + ": the same seed, the same track")
    gen.add_argument("--resolution", type=float, default=0.05, metavar="M",
                     help="metres per pixel (default: %(default)s)")
    gen.add_argument("--clockwise", action="store_true", help="drive clockwise (default: counter-clockwise)")
    add_out(gen, "output prefix", metavar="DIR/NAME")
    add_force(gen)
    gen.set_defaults(func=_generate)

    lst = cmds.add_parser("list", help="list the maps shipped with supsafe")
    lst.set_defaults(func=_list)

    info = cmds.add_parser("info", help="describe a map (shipped name or yaml path)")
    add_map(info, positional=True)
    info.add_argument("--binarize", choices=("yaml", "gym"), default="yaml",
                      help="free-space rule: yaml, map_server's thresholds, or gym, f1tenth_gym's pixel > 128 "
                      "(default: %(default)s)")
    info.set_defaults(func=_info)

    cen = cmds.add_parser(
        "centerline",
        help="extract a map's centerline csv from its free space (for SLAM maps without one)",
        description="Finds the loop around the track's inner wall in the map's drivable cells and writes it as "
        "x, y, w_right, w_left rows (default: NAME_centerline.csv beside the yaml).",
    )
    add_map(cen, positional=True)
    add_out(cen, "centerline csv to write", metavar="CSV", required=False,
            default_text="NAME_centerline.csv beside MAP")
    cen.add_argument("--clockwise", action="store_true", help="drive clockwise (default: counter-clockwise)")
    cen.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"),
                     help="start point (map coordinates [m]); also picks the loop where there are several")
    add_despeckle(cen)
    add_force(cen)
    cen.set_defaults(func=_centerline)

    chk = cmds.add_parser("check", help="check a map as a track: length, narrowest passage, tightest curve, warnings")
    add_map(chk, positional=True)
    add_out(chk, "also draw the map, centerline and widths into this PNG", metavar="PNG", required=False,
            default_text="no picture")
    add_despeckle(chk)
    chk.add_argument("--coverage", action="store_true",
                     help="also choose the default robust kernel for the map (as train and kernel build do, "
                          "through the kernel cache: seconds to a minute on a lab map) and report what it covers; "
                          "exit status 1 when no kernel covers the track")
    add_json(chk)
    add_force(chk)
    chk.set_defaults(func=_check)


def _generate(args: argparse.Namespace) -> int:
    from ..track.generator import generate_track, write_track

    track = generate_track(args.length, args.width, args.seed, args.resolution, clockwise=args.clockwise)
    command = "supsafe map generate " + " ".join(
        shlex.quote(a)
        for a in [
            "--length", f"{args.length:g}", "--width", f"{args.width:g}", "--seed", str(args.seed),
            "--resolution", f"{args.resolution:g}", *(["--clockwise"] if args.clockwise else []),
            "-o", args.out,
        ]
    )
    paths = write_track(track, args.out, force=args.force, command=command)
    h, w = track.image.shape
    print(
        f"wrote {', '.join(str(p) for p in paths)}: {fmt.metres(track.length)} loop, width "
        f"{fmt.number(track.width)} m, {w} x {h} px, max curvature {track.max_curvature:.3f} 1/m (limit "
        f"{track.curvature_limit:.3f}), thinnest wall {fmt.metres(track.min_wall)}"
    )
    return 0


def _list(args: argparse.Namespace) -> int:
    from ..track.maps import DEFAULT_MAP, shipped_maps

    maps = shipped_maps()
    if not maps:
        print("no shipped maps found", file=sys.stderr)
        return 1
    for name, path in maps.items():
        print(f"{name}{' (default)' if name == DEFAULT_MAP else ''}\t{path}")
    return 0


def _info(args: argparse.Namespace) -> int:
    from ..track.maps import load_map, resolve_map

    m = load_map(resolve_map(args.map), binarize=args.binarize)
    g = m.grid
    free = m.free
    print(f"name           {m.name}")
    print(f"yaml           {m.yaml_path}")
    print(f"size           {g.nx} x {g.ny} cells at {fmt.number(g.resolution)} m "
          f"({g.nx * g.resolution:.2f} x {g.ny * g.resolution:.2f} m)")
    print(f"origin         ({', '.join(fmt.number(v, 4) for v in m.origin)})")
    print(f"free cells     {int(free.sum()):,} ({fmt.percent(free.mean())})")
    print(f"hash           {g.hash:016x}")
    c, points = m.centerline, m.centerline_array
    if c is None or points is None:  # loaded together: both or neither
        print("centerline     none")
        return 0
    # Clearance of the centerline: distance-field value at each point.
    clear = np.array([g.distance(x, y) for x, y in points[:, :2]])
    print(f"centerline     {c.size} points, {fmt.metres(c.length)} ({c.length / 2.0:.1f} s at 2 m/s)")
    print(f"start pose     ({', '.join(fmt.number(v + 0.0, 4) for v in m.start_pose)})")
    print(f"clearance      min {fmt.metres(float(clear.min()))}, mean {fmt.metres(float(clear.mean()))} "
          "(distance field on the centerline)")
    return 0


def _centerline(args: argparse.Namespace) -> int:
    from ..track.centerline_extraction import extract_centerline, write_centerline_csv
    from ..track.maps import load_map, resolve_map

    path = resolve_map(args.map)
    out = Path(args.out) if args.out else path.with_name(f"{path.stem}_centerline.csv")
    refuse_to_replace(out, args.force)
    cl = extract_centerline(load_map(path, despeckle=despeckle_option(args)), clockwise=args.clockwise,
                            start=args.start)
    length = float(np.hypot(*np.diff(np.vstack([cl[:, :2], cl[:1, :2]]), axis=0).T).sum())
    command = "supsafe map centerline " + " ".join(shlex.quote(a) for a in [
        str(path), *(["--clockwise"] if args.clockwise else []),
        *(["--start", *(fmt.number(v) for v in args.start)] if args.start else [])])
    write_centerline_csv(out, cl, comment=f"x, y, w_right, w_left [m]: made by {command}")
    widths = cl[:, 2:].sum(axis=1)
    print(f"wrote {out}: {len(cl)} points, {fmt.metres(length)} loop, "
          f"{'clockwise' if args.clockwise else 'counter-clockwise'}, start ({cl[0, 0]:.2f}, {cl[0, 1]:.2f}), "
          f"width {fmt.metres(float(widths.min()))} to {fmt.metres(float(widths.max()))}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from ..track.check import check_map, write_check_png
    from ..track.maps import resolve_map

    path = resolve_map(args.map)
    refuse_to_replace(args.out, args.force)
    report = check_map(path, despeckle=despeckle_option(args))
    if args.out:
        write_check_png(report, args.out)
    figures, lines = report.to_dict(), report.lines()
    status = 0
    if args.coverage:
        kernel = _default_kernel_coverage(report)
        figures["kernel"] = kernel
        lines.append(f"kernel         {kernel['text']}")
        status = 0 if kernel["covered"] else 1
    if args.json:
        print(json.dumps(figures))
    else:
        print("\n".join(lines))
        if args.out:
            print(f"wrote {args.out}")
    return status


def _default_kernel_coverage(report) -> dict:
    """The per-map choice of the robust kernel on the checked map (its centerline, extracted if the
    map has none): what was chosen and what it covers, or why nothing covers the track."""
    import dataclasses

    from .._core import Centerline
    from ..safety.kernel_cache import get_kernel
    from ..safety.kernel_choice import KernelChoiceError, describe_params

    track = report.track_map
    if track.centerline is None:
        line = report.centerline
        track = dataclasses.replace(track, centerline=Centerline(line[:, :2], line[:, 2:4]), centerline_array=line)
    try:
        _, info = get_kernel(track, say=lambda text: print(text, file=sys.stderr, flush=True))
    except KernelChoiceError as exc:
        return {"covered": False, "chosen": None,
                "coverage": max((a.coverage.fraction for a in exc.attempts), default=0.0),
                "text": f"none: {exc}"}
    choice = info["choice"]
    chosen, covered = describe_params(choice.params), choice.coverage.fraction
    return {"covered": True, "chosen": chosen, "coverage": covered, "choice": choice.to_dict(),
            "text": f"{chosen}, covers {100 * covered:.0f} % of the centerline"}
