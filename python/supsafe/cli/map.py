"""`supsafe map ...`: generate a track, list the shipped maps, describe a map."""

from __future__ import annotations

import argparse
import shlex
import sys

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("map", help="generate, list and inspect track maps")
    cmds = parser.add_subparsers(dest="map_command", metavar="SUBCOMMAND")
    cmds.required = True

    gen = cmds.add_parser(
        "generate",
        help="generate a random closed track (yaml + png + centerline csv)",
        description="Writes OUT.yaml, OUT.png and OUT_centerline.csv for a smooth random loop.",
    )
    gen.add_argument("--length", type=float, required=True, help="centerline length [m]")
    gen.add_argument("--width", type=float, required=True, help="corridor width [m]")
    gen.add_argument("--seed", type=int, required=True, help="random seed (same seed, same track)")
    gen.add_argument("--resolution", type=float, default=0.05, help="metres per pixel (default 0.05)")
    gen.add_argument("--clockwise", action="store_true", help="drive clockwise (default counter-clockwise)")
    gen.add_argument("-o", "--output", required=True, metavar="DIR/NAME", help="output prefix")
    gen.add_argument("--force", action="store_true", help="overwrite existing files")
    gen.set_defaults(func=_generate)

    lst = cmds.add_parser("list", help="list the maps shipped with supsafe")
    lst.set_defaults(func=_list)

    info = cmds.add_parser("info", help="describe a map (shipped name or yaml path)")
    info.add_argument("map", help="shipped map name or path to a map yaml")
    info.add_argument("--binarize", choices=("yaml", "gym"), default="yaml",
                      help="free-space rule: map_server thresholds (default) or f1tenth_gym's pixel > 128")
    info.set_defaults(func=_info)


def _generate(args: argparse.Namespace) -> int:
    from ..track.generator import generate_track, write_track

    track = generate_track(args.length, args.width, args.seed, args.resolution, clockwise=args.clockwise)
    command = "supsafe map generate " + " ".join(
        shlex.quote(a)
        for a in [
            "--length", f"{args.length:g}", "--width", f"{args.width:g}", "--seed", str(args.seed),
            "--resolution", f"{args.resolution:g}", *(["--clockwise"] if args.clockwise else []),
            "-o", args.output,
        ]
    )
    paths = write_track(track, args.output, force=args.force, command=command)
    h, w = track.image.shape
    print(
        f"wrote {', '.join(str(p) for p in paths)}: {track.length:.2f} m loop, width {track.width:g} m, "
        f"{w} x {h} px, max curvature {track.max_curvature:.3f} 1/m (limit {track.curvature_limit:.3f}), "
        f"thinnest wall {track.min_wall:.2f} m"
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
    print(f"size           {g.nx} x {g.ny} cells at {g.resolution:g} m ({g.nx * g.resolution:.2f} x {g.ny * g.resolution:.2f} m)")
    print(f"origin         {m.origin}")
    print(f"free cells     {int(free.sum())} ({100.0 * free.mean():.1f} %)")
    print(f"hash           {g.hash:016x}")
    if m.centerline is None:
        print("centerline     none")
        return 0
    c = m.centerline
    # Clearance of the centerline: distance-field value at each point.
    clear = np.array([g.distance(x, y) for x, y in m.centerline_array[:, :2]])
    print(f"centerline     {c.size} points, {c.length:.2f} m ({c.length / 2.0:.1f} s at 2 m/s)")
    print(f"start pose     {tuple(round(v, 4) for v in m.start_pose)}")
    print(f"clearance      min {clear.min():.2f} m, mean {clear.mean():.2f} m (distance field on the centerline)")
    return 0
