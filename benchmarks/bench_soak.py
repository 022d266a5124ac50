"""The soak on the paper's tracks (issue 14's target: 0 contacts everywhere):
`PYTHONPATH=python:build/python python3 benchmarks/bench_soak.py [--steps N] [--shared DIR] [--tracks aut,esp]
[--json]`.

For each track: both agents (random, adversarial) under the nominal car, the reality profile, and the
nominal car with a third of the kernel model's friction, ``--steps`` supervised planner steps each
(default 10^6; 10 physics-step poses checked per planner step). Kernels come from the on-disk cache
(robust profile; built once, 4-11 s each). Prints contacts, interventions, no_safe_action, stops and
wall_s per run; exits 1 when any run had a contact.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from supsafe.safety.kernel_cache import get_kernel
from supsafe.safety.soak import AGENTS, SoakConfig, run_soak
from supsafe.track.maps import load_map

TRACKS = ("aut", "esp", "gbr", "mco")
#: (name, profile, friction scale)
SETTINGS = (("nominal", "nominal", 1.0), ("reality", "reality", 1.0), ("mu/3", "nominal", 1.0 / 3.0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="planner steps per run (default: %(default)s)")
    ap.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared",
                    help="folder holding maps/<track>/ (default: ../shared)")
    ap.add_argument("--tracks", default=",".join(TRACKS), help="comma-separated (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="one JSON object per run instead of the table")
    args = ap.parse_args(argv)
    runs = []
    if not args.json:
        print(f"{'track':5} {'agent':11} {'setting':8} {'steps':>9} {'contacts':>8} {'interv.':>9} "
              f"{'no_safe':>7} {'stops':>6} {'wall_s':>7}")
    for name in args.tracks.split(","):
        yaml = next((args.shared / "maps" / name).glob("*.yaml"))
        track = load_map(yaml)
        start = time.perf_counter()
        kernel, info = get_kernel(track, profile="robust")
        kernel_s = time.perf_counter() - start
        for agent in AGENTS:
            for setting, profile, mu_scale in SETTINGS:
                r = run_soak(track, kernel, SoakConfig(steps=args.steps, agent=agent, profile=profile,
                                                       mu_scale=mu_scale, seed=args.seed))
                r.update(track=name, setting=setting, kernel_cached=info["cached"], kernel_s=kernel_s)
                runs.append(r)
                if args.json:
                    print(json.dumps(r), flush=True)
                else:
                    print(f"{name:5} {agent:11} {setting:8} {r['steps']:9d} {r['contacts']:8d} "
                          f"{r['interventions']:9d} {r['no_safe_action']:7d} {r['stops']:6d} {r['wall_s']:7.1f}",
                          flush=True)
    bad = [r for r in runs if r["contacts"]]
    if not args.json:
        total = sum(r["wall_s"] for r in runs)
        print(f"{len(runs)} runs, {sum(r['steps'] for r in runs):,} steps, {total:.0f} s; "
              f"{'no contact' if not bad else f'{len(bad)} with contacts'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
