"""`supsafe kernel ...`: build, audit, export and show viability kernels."""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("kernel", help="build, audit, export and show viability kernels")
    cmds = parser.add_subparsers(dest="kernel_command", metavar="SUBCOMMAND")
    cmds.required = True

    b = cmds.add_parser(
        "build",
        help="build a kernel for a map and save it",
        description="Builds the viability kernel of MAP (a map yaml or a shipped map name) and writes OUT.",
    )
    b.add_argument("map", metavar="MAP_YAML", help="map yaml path or shipped map name")
    b.add_argument("-o", "--output", required=True, metavar="OUT", help="kernel file to write")
    b.add_argument("--profile", choices=("robust", "paper"), default="robust",
                   help="robust (sound, default) or paper (the authors' choices)")
    b.add_argument("--cells-per-metre", type=float, help="x/y cells per metre (default 40)")
    b.add_argument("--headings", type=int, help="heading bins (default: robust 61, paper 41)")
    b.add_argument("--modes", type=int, help="steering modes over +-max steer (default 9)")
    b.add_argument("--speed", type=float, help="constant speed [m/s] (default 2)")
    b.add_argument("--transition-time", type=float, help="seconds a mode is held (default: robust 0.3, paper 0.4)")
    b.add_argument("--margin", type=float,
                   help="robust: clearance around the car [m] (default 0); paper: track shrink [m] (default 0.2)")
    b.add_argument("--threads", type=int, default=0, help="worker threads (default: all cores)")
    b.add_argument("--json", action="store_true", help="end with one JSON object of the figures")
    b.set_defaults(func=_build)

    a = cmds.add_parser("audit", help="measure a kernel's soundness by simulation")
    a.add_argument("kernel", metavar="KERNEL", help="kernel file")
    a.add_argument("--map", required=True, metavar="MAP_YAML", help="the map the kernel was built for")
    a.add_argument("--samples", type=int, default=100000, help="continuous states to sample (default 100000)")
    a.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    a.add_argument("--threads", type=int, default=0, help="worker threads (default: all cores)")
    a.add_argument("--json", action="store_true", help="end with one JSON object of the figures")
    a.set_defaults(func=_audit)

    e = cmds.add_parser("export", help="export a kernel as a numpy .npz")
    e.add_argument("kernel", metavar="KERNEL", help="kernel file")
    e.add_argument("-o", "--output", required=True, metavar="FILE.npz", help="npz file to write")
    e.add_argument("--map", metavar="MAP_YAML", help="check the kernel against this map first")
    e.set_defaults(func=_export)

    s = cmds.add_parser("show", help="plot a kernel over its track for a few headings")
    s.add_argument("kernel", metavar="KERNEL", help="kernel file")
    s.add_argument("--map", required=True, metavar="MAP_YAML", help="the map the kernel was built for")
    s.add_argument("-o", "--output", required=True, metavar="PNG", help="image to write")
    s.add_argument("--headings", default="0,90,180,270", help="world headings in degrees (default 0,90,180,270)")
    s.set_defaults(func=_show)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


class _Progress:
    """Sweep progress on stderr: one updating line on a terminal, a line per update otherwise."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def __call__(self, iteration: int, removed: int) -> None:
        msg = f"  sweep {iteration:4d}: removed {removed:>12,} states  ({time.perf_counter() - self.t0:6.1f} s)"
        if self.tty:
            print("\r" + msg, end="" if removed else "\n", file=sys.stderr, flush=True)
        else:
            print(msg, file=sys.stderr, flush=True)


def _build(args: argparse.Namespace) -> int:
    from ..safety.kernel import build_kernel, kernel_params, kernel_summary
    from ..track.maps import load_map

    track = load_map(args.map)
    params = kernel_params(
        args.profile,
        cells_per_metre=args.cells_per_metre,
        headings=args.headings,
        modes=args.modes,
        speed=args.speed,
        transition_time=args.transition_time,
        margin=args.margin,
    )
    print(f"building the {args.profile} kernel of {track.yaml_path} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    kernel = build_kernel(track, params=params, threads=args.threads, progress=_Progress())
    wall = time.perf_counter() - t0
    out = os.fspath(args.output)
    parent = os.path.dirname(out)
    if parent:
        os.makedirs(parent, exist_ok=True)
    try:
        kernel.save(out)
    except RuntimeError as exc:
        raise RuntimeError(str(exc).removeprefix("supsafe: ")) from None
    size = os.path.getsize(out)
    summ = kernel_summary(kernel)
    figures = {
        "map": str(track.yaml_path),
        "output": out,
        "profile": args.profile,
        "grid": summ["grid"],
        "cell_size": summ["cell_size"],
        "states": summ["states"],
        "drivable_states": summ["drivable_states"],
        "safe_states": summ["safe_states"],
        "safe_fraction": summ["safe_fraction"],
        "safe_fraction_of_free": summ["safe_fraction_of_free"],
        "iterations": summ["iterations"],
        "build_s": summ["build_s"],
        "wall_s": wall,
        "peak_rss_mb": _peak_rss_mb(),
        "file_bytes": size,
        "empty": summ["empty"],
    }
    nx, ny, nh, ns = summ["grid"]
    print(f"grid:        {nx} x {ny} cells of {100 * summ['cell_size']:.2f} cm, {nh} headings, {ns} steering bins")
    print(f"states:      {summ['states']:,} ({summ['drivable_states']:,} drivable)")
    if summ["empty"]:
        reason = "no drivable state on this map" if summ["drivable_states"] == 0 else "no state is recursively safe"
        print(f"safe:        0 — the kernel is EMPTY ({reason}); a supervisor with it can only stop")
    else:
        print(f"safe:        {summ['safe_states']:,} = {100 * summ['safe_fraction']:.2f} % of drivable "
              f"({100 * summ['safe_fraction_of_free']:.2f} % of states on free cells)")
    print(f"iterations:  {summ['iterations']}")
    print(f"time:        {summ['build_s']:.2f} s build ({wall:.2f} s wall)")
    print(f"peak memory: {figures['peak_rss_mb']:.0f} MB")
    print(f"file:        {out} ({size / 1e6:.2f} MB)")
    if args.json:
        print(json.dumps(figures))
    return 0


def _audit(args: argparse.Namespace) -> int:
    from ..errors import SupsafeError
    from ..safety.kernel import load_kernel
    from ..track.maps import load_map

    if args.samples < 0:
        raise SupsafeError(f"--samples must be >= 0, got {args.samples}")
    track = load_map(args.map)
    kernel = load_kernel(args.kernel, track)
    r = kernel.audit(track.grid, samples=args.samples, seed=args.seed, threads=args.threads)
    figures = {
        "kernel": os.fspath(args.kernel),
        "profile": kernel.params.to_dict()["profile"],
        "samples": r["samples"],
        "violations": r["violations"],
        "violation_rate": r["violation_rate"],
        "all_modes_collide": r["all_collide"],
        "seed": args.seed,
        "audit_s": r["seconds"],
    }
    if kernel.empty:
        print("the kernel is EMPTY: nothing to audit (0 samples)")
    else:
        print(f"samples:     {r['samples']:,} continuous states in kernel cells (seed {args.seed})")
        print(f"violations:  {r['violations']:,} ({100 * r['violation_rate']:.4f} %): no mode keeps the car "
              f"collision-free and in the kernel ({r['all_collide']:,} where every mode collides)")
        print(f"time:        {r['seconds']:.2f} s")
    if args.json:
        print(json.dumps(figures))
    return 0


def _read_any(path: str, map_arg):
    from ..safety.kernel import load_kernel, read_kernel
    from ..track.maps import load_map

    if map_arg:
        return load_kernel(path, load_map(map_arg))
    return read_kernel(path)


def _export(args: argparse.Namespace) -> int:
    from ..safety.kernel import export_npz

    kernel = _read_any(args.kernel, args.map)
    out = export_npz(kernel, args.output)
    print(f"wrote {out}: safe {list(kernel.safe.shape)} bool, origin, cell_size, headings")
    return 0


def _show(args: argparse.Namespace) -> int:
    from ..errors import SupsafeError
    from ..safety.kernel import load_kernel, plot_kernel
    from ..track.maps import load_map

    try:
        degs = [float(x) for x in args.headings.split(",") if x.strip()]
    except ValueError:
        raise SupsafeError(f"--headings must be comma-separated degrees, got {args.headings!r}") from None
    if not degs:
        raise SupsafeError("--headings is empty")
    track = load_map(args.map)
    kernel = load_kernel(args.kernel, track)
    out = plot_kernel(kernel, track, args.output, headings=degs)
    print(f"wrote {out}")
    return 0
