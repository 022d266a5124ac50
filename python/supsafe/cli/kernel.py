"""`supsafe kernel ...`: build, audit, export and show viability kernels."""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

from .._core import KernelParams, VehicleParams
from ..errors import SupsafeError
from ..rl.train_config import default_speeds
from . import format as fmt
from .options import (
    MAP_HELP,
    add_despeckle,
    add_extract_centerline,
    add_force,
    add_json,
    add_kernel_options,
    add_map,
    add_out,
    add_seed,
    despeckle_option,
    extract_centerline_if_asked,
    int_option,
    refuse_to_replace,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("kernel", help="build, audit, export and show viability kernels")
    cmds = parser.add_subparsers(dest="kernel_command", metavar="SUBCOMMAND")
    cmds.required = True

    b = cmds.add_parser(
        "build",
        help="build a kernel for a map and save it",
        description="Builds the viability kernel of MAP (a map yaml or a shipped map name) and writes FILE.",
    )
    add_map(b, positional=True)
    add_extract_centerline(b)
    add_despeckle(b)
    add_out(b, "kernel file to write", metavar="FILE")
    add_kernel_options(b, kernel_file=False, profile_aliases=("--profile",))
    b.add_argument("--cells-per-metre", type=float, metavar="N",
                   help=f"x/y cells per metre (default: {_profile_default('cells_per_metre')})")
    b.add_argument("--headings", type=int, metavar="N", help=f"heading bins (default: {_profile_default('headings')})")
    b.add_argument("--modes", type=int, metavar="N",
                   help=f"steering modes over +-max steer (default: {_profile_default('modes')})")
    b.add_argument("--speed", type=float, metavar="M_PER_S",
                   help=f"constant speed [m/s] (default: {_profile_default('speed')})")
    b.add_argument("--max-speed", type=float, metavar="M_PER_S",
                   help="modes over steering and speed up to this speed, with braking to a stop (a kernel that "
                   "certifies speed choices; default: constant speed)")
    b.add_argument("--speeds", type=int, metavar="N",
                   help="speed levels up to --max-speed (default: one per 0.5 m/s)")
    b.add_argument("--mu", type=float, metavar="MU",
                   help="friction of the floor the kernel assumes (default: the vehicle model's, "
                   f"{VehicleParams().mu:g}); recorded in the kernel file")
    b.add_argument("--transition-time", type=float, metavar="S",
                   help=f"seconds a mode is held (default: {_profile_default('transition_time')})")
    b.add_argument("--margin", type=float, metavar="M",
                   help="clearance around the car (robust) or track shrink (paper) [m] "
                   f"(default: {_profile_default('margin')})")
    b.add_argument("--threads", type=int, default=0, metavar="N", help="worker threads (default: 0, all cores)")
    b.add_argument("--no-table-cache", action="store_true",
                   help="generate a speed kernel's successor table even if the table cache (the 'tables' folder "
                        "of the kernel cache) holds it, and do not keep it there: to time a cold build")
    add_force(b)
    add_json(b)
    b.set_defaults(func=_build)

    a = cmds.add_parser("audit", help="measure a kernel's soundness by simulation")
    a.add_argument("kernel", metavar="KERNEL", help="kernel file")
    add_map(a, required=True, help=MAP_HELP + ": the map the kernel was built for")
    add_despeckle(a)
    a.add_argument("--samples", type=int, default=100000, metavar="N",
                   help="continuous states to sample (default: %(default)s)")
    add_seed(a)
    a.add_argument("--threads", type=int, default=0, metavar="N", help="worker threads (default: 0, all cores)")
    add_json(a)
    a.set_defaults(func=_audit)

    e = cmds.add_parser("export", help="export a kernel as a numpy .npz")
    e.add_argument("kernel", metavar="KERNEL", help="kernel file")
    add_out(e, "npz file to write", metavar="FILE.npz")
    add_map(e, default_text="no check", help=MAP_HELP + ": check the kernel against this map first")
    add_despeckle(e)
    add_force(e)
    e.set_defaults(func=_export)

    s = cmds.add_parser("show", help="plot a kernel over its track for a few headings, or along the track",
                        description="Plots KERNEL over MAP: one panel per world heading (--headings), or, with "
                        "--along-track, per cell the share of steering bins safe at the heading bin nearest the "
                        "local track direction, and the width of the track with a safe bin along the centerline.")
    s.add_argument("kernel", metavar="KERNEL", help="kernel file")
    add_map(s, required=True, help=MAP_HELP + ": the map the kernel was built for")
    add_despeckle(s)
    add_out(s, "image to write", metavar="PNG")
    s.add_argument("--headings", default=None, metavar="DEGREES",
                   help=f"world headings in degrees (default: {_SHOW_HEADINGS})")
    s.add_argument("--along-track", action="store_true",
                   help="slice along the track direction instead of at fixed headings (needs the map's centerline)")
    add_force(s)
    s.set_defaults(func=_show)


_SHOW_HEADINGS = "0,90,180,270"


def _profile_default(field: str) -> str:
    """A kernel parameter's default as the help states it: one value, or one per profile."""
    robust, paper = (p.to_dict()[field] for p in (KernelParams.robust(), KernelParams.paper()))
    return f"{robust:g}" if robust == paper else f"robust {robust:g}, paper {paper:g}"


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
    from ..safety.coverage import centerline_coverage
    from ..safety.kernel import build_kernel, kernel_params, kernel_summary
    from ..safety.kernel_choice import DEFAULT_TARGET_COVERAGE, choose_kernel_params, empty_kernel_message
    from ..track.centerline_checks import validate_track
    from ..track.maps import load_map

    if args.max_speed is not None and args.speed is not None:
        raise SupsafeError("give --speed (a constant-speed kernel) or --max-speed (speed modes), not both")
    if args.speeds is not None and args.max_speed is None:
        raise SupsafeError("--speeds needs --max-speed")
    speeds = None
    if args.max_speed is not None:
        speeds = args.speeds if args.speeds is not None else default_speeds(args.max_speed)
    params = kernel_params(
        args.kernel_profile,
        cells_per_metre=args.cells_per_metre,
        headings=args.headings,
        modes=args.modes,
        speed=args.speed if args.max_speed is None else args.max_speed,
        speeds=speeds,
        transition_time=args.transition_time,
        margin=args.margin,
        mu=args.mu,
    )
    extract_centerline_if_asked(args, args.map)
    track = load_map(args.map, despeckle=despeckle_option(args))
    validate_track(track)  # a centerline in another frame: one line now, not after the build
    refuse_to_replace(args.out, args.force)
    tables = None if args.no_table_cache else True
    t0 = time.perf_counter()
    choice = None
    if (args.kernel_profile == "robust" and args.modes is None and args.speed is None and args.max_speed is None
            and track.centerline is not None):
        # The default: modes and speed chosen so that the kernel covers the centerline (kernel_choice).
        def build(p):
            started = time.perf_counter()
            k = build_kernel(track, params=p, threads=args.threads, progress=_Progress(), table_cache=tables)
            return k, {"build_s": time.perf_counter() - started, "cached": False}

        choice = choose_kernel_params(track, base=params, progress=_say, build=build)
        kernel = choice.kernel
        _say(choice.describe())
    else:
        print(f"building the {args.kernel_profile} kernel of {track.yaml_path} ...", file=sys.stderr, flush=True)
        kernel = build_kernel(track, params=params, threads=args.threads, progress=_Progress(), table_cache=tables)
    wall = time.perf_counter() - t0
    if kernel.empty:
        # Nothing to save: an empty kernel supervises nothing. Say where and what would help.
        raise SupsafeError(empty_kernel_message(kernel, track))
    coverage = choice.coverage if choice is not None else (
        centerline_coverage(kernel, track) if track.centerline is not None else None)
    if coverage is not None and coverage.fraction < DEFAULT_TARGET_COVERAGE:
        _say(f"warning: this kernel {coverage.describe()}")
    out = os.fspath(args.out)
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
        "profile": args.kernel_profile,
        "grid": summ["grid"],
        "cell_size": summ["cell_size"],
        "states": summ["states"],
        "drivable_states": summ["drivable_states"],
        "safe_states": summ["safe_states"],
        "safe_fraction": summ["safe_fraction"],
        "safe_fraction_of_free": summ["safe_fraction_of_free"],
        "iterations": summ["iterations"],
        "build_s": summ["build_s"],
        "table_s": float(kernel.stats["table_seconds"]),
        "wall_s": wall,
        "peak_rss_mb": _peak_rss_mb(),
        "file_bytes": size,
        "empty": summ["empty"],
        "modes": int(kernel.params.mode_count),
        "steering_modes": int(kernel.params.modes),
        "speeds": int(kernel.params.speeds),
        "speed": float(kernel.params.speed),
        "max_speed": float(kernel.params.speed),
        "headings": int(kernel.params.headings),
        "cells_per_metre": float(kernel.params.cells_per_metre),
        "mu": float(kernel.params.vehicle.mu),
        "centerline_coverage": None if coverage is None else coverage.to_dict(),
        "choice": None if choice is None else choice.to_dict(),
    }
    nx, ny, nh, ns = summ["grid"]
    print(f"grid:        {nx} x {ny} cells of {fmt.number(100 * summ['cell_size'])} cm, "
          f"{fmt.count(nh, 'heading')}, {fmt.count(ns, 'steering bin')}")
    if kernel.params.speeds > 1:
        print(f"modes:       {fmt.count(int(kernel.params.mode_count), 'mode')} "
              f"({fmt.count(int(kernel.params.modes), 'steering level')} x stop and 4 speed steps), "
              f"{fmt.count(int(kernel.params.speeds), 'speed level')} up to {kernel.params.speed:g} m/s")
    else:
        print(f"modes:       {fmt.count(int(kernel.params.modes), 'steering mode')} at {kernel.params.speed:g} m/s"
              + ("" if choice is None else f" (chosen for this map: {len(choice.attempts)} tried)"))
    print(f"states:      {summ['states']:,} ({summ['drivable_states']:,} drivable)")
    print(f"safe:        {summ['safe_states']:,} = {fmt.percent(summ['safe_fraction'], 2)} of drivable "
          f"({fmt.percent(summ['safe_fraction_of_free'], 2)} of states on free cells)")
    if coverage is not None:
        print(f"centerline:  {coverage.describe()}")
    print(f"iterations:  {summ['iterations']}")
    print(f"time:        {fmt.seconds(summ['build_s'])} build ({fmt.seconds(wall)} wall)")
    print(f"peak memory: {figures['peak_rss_mb']:.0f} MB")
    print(f"file:        {out} ({size / 1e6:.2f} MB)")
    if args.json:
        print(json.dumps(figures))
    return 0


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _audit(args: argparse.Namespace) -> int:
    from ..safety.kernel import load_kernel
    from ..track.maps import load_map

    if args.samples < 0:
        raise SupsafeError(f"--samples must be >= 0, got {args.samples}")
    seed = int_option("seed", args.seed, minimum=0)
    track = load_map(args.map, despeckle=despeckle_option(args))
    kernel = load_kernel(args.kernel, track)
    if kernel.empty:
        # Vacuously "0 violations" is no evidence: an empty kernel is never reported sound.
        raise SupsafeError(f"{os.fspath(args.kernel)}: the kernel is EMPTY (0 safe states): nothing can be sampled, "
                           "and an empty kernel is not a sound supervisor")
    r = kernel.audit(track.grid, samples=args.samples, seed=seed, threads=args.threads)
    figures = {
        "kernel": os.fspath(args.kernel),
        "profile": kernel.params.to_dict()["profile"],
        "safe_states": int(kernel.stats["safe_states"]),
        "samples": r["samples"],
        "violations": r["violations"],
        "violation_rate": r["violation_rate"],
        "all_modes_collide": r["all_collide"],
        "seed": seed,
        "audit_s": r["seconds"],
    }
    print(f"samples:     {r['samples']:,} continuous states sampled in the kernel's "
          f"{kernel.stats['safe_states']:,} safe states (seed {seed})")
    print(f"violations:  {r['violations']:,} ({fmt.percent(r['violation_rate'], 4)}): no mode keeps the car "
          f"collision-free and in the kernel ({r['all_collide']:,} where every mode collides)")
    print(f"time:        {fmt.seconds(r['seconds'])}")
    if args.json:
        print(json.dumps(figures))
    if r["samples"] == 0:
        raise SupsafeError("the audit sampled no state (--samples 0): it says nothing about soundness")
    return 0


def _read_any(path: str, map_arg, despeckle: int | None = None):
    from ..safety.kernel import load_kernel, read_kernel
    from ..track.maps import load_map

    if map_arg:
        return load_kernel(path, load_map(map_arg, despeckle=despeckle))
    return read_kernel(path)


def _export(args: argparse.Namespace) -> int:
    from ..safety.kernel import export_npz

    refuse_to_replace(args.out, args.force)
    kernel = _read_any(args.kernel, args.map, despeckle_option(args))
    out = export_npz(kernel, args.out)
    print(f"wrote {out}: safe {list(kernel.safe.shape)} bool, origin, cell_size, headings")
    return 0


def _show(args: argparse.Namespace) -> int:
    from ..safety.kernel import load_kernel, plot_kernel
    from ..track.maps import load_map

    if args.along_track:
        return _show_along_track(args)
    headings = _SHOW_HEADINGS if args.headings is None else args.headings
    try:
        degs = [float(x) for x in headings.split(",") if x.strip()]
    except ValueError:
        raise SupsafeError(f"--headings must be comma-separated degrees, got {headings!r}") from None
    if not degs:
        raise SupsafeError("--headings is empty")
    refuse_to_replace(args.out, args.force)
    track = load_map(args.map, despeckle=despeckle_option(args))
    kernel = load_kernel(args.kernel, track)
    out = plot_kernel(kernel, track, args.out, headings=degs)
    print(f"wrote {out}")
    return 0


def _show_along_track(args: argparse.Namespace) -> int:
    from ..safety.along_track import kernel_along_track
    from ..safety.kernel import load_kernel
    from ..studies.plots import plot_kernel_along_track
    from ..track.maps import load_map

    if args.headings is not None:
        raise SupsafeError("--along-track slices at the track's own direction: give it or --headings, not both")
    refuse_to_replace(args.out, args.force)
    track = load_map(args.map, despeckle=despeckle_option(args))
    kernel = load_kernel(args.kernel, track)
    along = kernel_along_track(kernel, track)
    out = plot_kernel_along_track(kernel, track, args.out, along=along)
    thin = along.thinnest()
    print(f"wrote {out}: {fmt.percent(float(along.any_safe.mean()), 0)} of the track's cells have a safe steering "
          f"bin at the track direction; thinnest at ({thin['x']:.2f}, {thin['y']:.2f}), s = {thin['s']:.1f} m: "
          f"{thin['safe_width']:.2f} m of {thin['track_width']:.2f} m wide")
    return 0
