"""The per-map kernel choice on narrow tracks and the paper's tracks (issue 12: never an empty kernel
where the track is drivable).

Per map: the narrowest passage (centerline widths), the default robust kernel's centerline coverage,
the chosen parameters and their coverage, the builds it took and their time, and the robust audit's
violations for the chosen kernel.

    PYTHONPATH=python:build/python python3 benchmarks/bench_kernel_choice.py [--maps NAME ...]
        [--samples 100000] [--threads 2] [--json OUT]

Maps: the narrow test tracks of supsafe.track.narrow (written to a temporary folder) and
../shared/maps/{aut,esp,gbr,mco}; ``--maps`` picks some by name (``lab65`` and other shipped maps too).
Target (issue 12): every track whose narrowest passage is >= 0.7 m covered >= 90 %, audit 0 violations.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from supsafe.errors import SupsafeError
from supsafe.safety.kernel import build_kernel
from supsafe.safety.kernel_choice import KernelChoiceError, choose_kernel_params, describe_params
from supsafe.track.maps import load_map
from supsafe.track.narrow import NARROW_TRACKS, write_narrow_tracks

REPO = Path(__file__).resolve().parents[1]
PAPER = [REPO.parent / "shared" / "maps" / n / f"{n}.yaml" for n in ("aut", "esp", "gbr", "mco")]


def _maps(names, folder: Path) -> list:
    narrow = [n for n in NARROW_TRACKS if names is None or n in names]
    out = list(write_narrow_tracks(folder, narrow))
    out += [p for p in PAPER if p.is_file() and (names is None or p.stem in names)]
    out += [n for n in (names or []) if n not in NARROW_TRACKS and n not in {p.stem for p in PAPER}]
    return out


def _row(path, samples: int, threads: int) -> dict:
    track = load_map(path, require_centerline=True)
    builds = []

    def build(params):
        t0 = time.perf_counter()
        kernel = build_kernel(track, params=params, threads=threads, table_cache=None)
        builds.append(time.perf_counter() - t0)
        return kernel, {"build_s": builds[-1]}

    t0 = time.perf_counter()
    row = {"map": track.name}
    try:
        choice = choose_kernel_params(track, build=build,
                                      progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True))
    except KernelChoiceError as exc:
        first = exc.attempts[0].coverage
        narrowest = first.narrowest_passage
        row.update(narrowest=narrowest.width, where=[narrowest.x, narrowest.y],
                   default_coverage=first.fraction, chosen=None, coverage=None, builds=len(builds),
                   choice_s=time.perf_counter() - t0, error=str(exc))
        return row
    first = choice.attempts[0].coverage
    audit = choice.kernel.audit(track.grid, samples=samples, seed=0, threads=threads)
    row.update(
        narrowest=first.narrowest_passage.width,
        where=[first.narrowest_passage.x, first.narrowest_passage.y],
        default_coverage=first.fraction,
        chosen=describe_params(choice.params),
        coverage=choice.coverage.fraction,
        safe_states=int(choice.kernel.stats["safe_states"]),
        builds=len(builds),
        chosen_build_s=builds[-1],
        choice_s=time.perf_counter() - t0,
        audit_samples=int(audit["samples"]),
        audit_violations=int(audit["violations"]),
    )
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", nargs="+", default=None, metavar="NAME")
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", default=None, metavar="OUT")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for path in _maps(args.maps, Path(folder)):
            print(f"{Path(str(path)).stem} ...", file=sys.stderr, flush=True)
            try:
                rows.append(_row(path, args.samples, args.threads))
            except SupsafeError as exc:
                rows.append({"map": Path(str(path)).stem, "error": str(exc)})
    print(f"{'map':12s} {'narrowest':>9s} {'default':>7s} {'chosen':28s} {'cover':>5s} {'builds':>6s} "
          f"{'build s':>7s} {'choice s':>8s} {'audit':>14s}")
    for r in rows:
        if r.get("chosen") is None:
            print(f"{r['map']:12s} {r.get('narrowest', float('nan')):8.2f}m {100 * r.get('default_coverage', 0):6.0f}% "
                  f"NONE: {r.get('error', '')[:160]}")
            continue
        print(f"{r['map']:12s} {r['narrowest']:8.2f}m {100 * r['default_coverage']:6.0f}% {r['chosen']:28s} "
              f"{100 * r['coverage']:4.0f}% {r['builds']:6d} {r['chosen_build_s']:7.1f} {r['choice_s']:8.1f} "
              f"{r['audit_violations']:>3d}/{r['audit_samples']:<10,d}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
