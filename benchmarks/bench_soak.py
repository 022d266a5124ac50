"""The soak on the paper's tracks (issue 14's target: 0 contacts everywhere):
`PYTHONPATH=python:build/python python3 benchmarks/bench_soak.py [--steps N] [--shared DIR] [--tracks aut,esp]
[--json]`.

For each track: both agents (random, adversarial) under the nominal car, the reality profile, and the
nominal car with a third of the kernel model's friction, ``--steps`` supervised planner steps each
(default 10^6; 10 physics-step poses checked per planner step). Kernels come from the on-disk cache
(robust profile; built once, 4-11 s each). Prints contacts, interventions, no_safe_action, stops and
wall_s per run; exits 1 when any run had a contact.

With ``--max-speed V`` (issue 12's "live after a stop"): ``--maps`` (shipped names, yaml paths, paper
track names or narrow track names of :mod:`supsafe.track.narrow`) under a kernel of speed modes up to
V (``--speeds``, ``--cells-per-metre``, ``--modes``; built in-process), both agents choosing speed,
the simulated floor at the kernel's friction, at half and at a third (``--scales``), and further
kernels built with the frictions of ``--low-mu`` each driving a floor of its friction. Kernels are
live (``--live 0``: the parking kernel); a live kernel may be empty at coarse cells or low friction,
which gives one ``kernel_empty`` row instead of runs. ``--standstill-probe N`` first supervises N
standstill states where the kernel vouches a moving mode once each (``--steps 0``: only that).
Prints contacts, stops, restarts, the longest stop, stops with a moving mode and the longest time to
move off in those, unfinished stops, laps and stops per lap.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from supsafe.rl.train_config import speed_kernel_params
from supsafe.safety.kernel import build_kernel
from supsafe.safety.kernel_cache import get_kernel
from supsafe.safety.soak import AGENTS, SoakConfig, moving_modes_mask, run_soak
from supsafe.safety.supervisor import make_supervisor
from supsafe.track.generator import write_track
from supsafe.track.maps import load_map
from supsafe.track.narrow import NARROW_TRACKS, make_narrow_track

TRACKS = ("aut", "esp", "gbr", "mco")
#: (name, profile, friction scale)
SETTINGS = (("nominal", "nominal", 1.0), ("reality", "reality", 1.0), ("mu/3", "nominal", 1.0 / 3.0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000,
                    help="planner steps per run (default: %(default)s; with --max-speed 0: no soak)")
    ap.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared",
                    help="folder holding maps/<track>/ (default: ../shared)")
    ap.add_argument("--tracks", default=",".join(TRACKS), help="comma-separated (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="one JSON object per run instead of the table")
    ap.add_argument("--max-speed", type=float, default=None, help="soak under kernels of speed modes up to this")
    ap.add_argument("--maps", default="lab17", help="with --max-speed: comma-separated maps (default: %(default)s)")
    ap.add_argument("--speeds", type=int, default=None, help="with --max-speed: speed levels (default: 1 per 0.5 m/s)")
    ap.add_argument("--cells-per-metre", type=float, default=20.0, help="with --max-speed (default: %(default)s)")
    ap.add_argument("--modes", type=int, default=5, help="with --max-speed: steering levels (default: %(default)s)")
    ap.add_argument("--scales", default="1,0.5,0.3333",
                    help="with --max-speed: floor friction / the kernel's ('': only the low-mu kernels)")
    ap.add_argument("--low-mu", default="0.35",
                    help="with --max-speed: comma-separated frictions of further kernels, each driving a floor of "
                         "its friction (default: %(default)s; '': none)")
    ap.add_argument("--live", type=int, choices=(0, 1), default=1,
                    help="with --max-speed: 1 live kernels (default), 0 the parking kernel (KernelParams.live)")
    ap.add_argument("--standstill-probe", type=int, default=0, metavar="N",
                    help="with --max-speed: before the soaks, N standstill states where the kernel vouches a moving "
                         "mode, each supervised once with a random moving request; counts the stops commanded "
                         "(the nearest-mode search choosing a stop over a certified moving mode)")
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/bench_soak_maps"),
                    help="with --max-speed: where narrow tracks are written (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.max_speed is not None:
        return _speed(args)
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


def _speed_map(name: str, args):
    if name in NARROW_TRACKS:
        return load_map(write_track(make_narrow_track(name), args.workdir / name / name, force=True)[0])
    if name in TRACKS:
        return load_map(next((args.shared / "maps" / name).glob("*.yaml")))
    return load_map(name)


def _speed(args) -> int:
    """The liveness table under kernels of speed modes (see the module doc)."""
    runs = []
    if not args.json:
        print(f"{'map':11} {'kernel_mu':>9} {'floor_mu':>8} {'agent':11} {'steps':>7} {'contacts':>8} {'stops':>6} "
              f"{'restarts':>8} {'max_stop_s':>10} {'w/ mode':>7} {'move_off_s':>10} {'unfinished':>10} "
              f"{'laps':>7} {'stops/lap':>9} {'v_mean':>6} {'wall_s':>6}")
    for name in args.maps.split(","):
        track = _speed_map(name, args)
        scales = [float(f) for f in args.scales.split(",") if f]
        low_mus = [float(mu) for mu in args.low_mu.split(",") if mu]
        settings = []
        for mu, floor_scales in ([(None, scales)] if scales else []) + [(mu, [1.0]) for mu in low_mus]:
            params = speed_kernel_params(args.max_speed, args.speeds, mu, cells_per_metre=args.cells_per_metre,
                                         modes=args.modes, live=args.live)
            start = time.perf_counter()
            kernel = build_kernel(track, params=params, threads=2)
            settings += [((kernel, time.perf_counter() - start), scale) for scale in floor_scales]
        for (kernel, build_s), scale in settings:
            if kernel.stats["safe_states"] == 0:  # a live kernel can be empty: no supervisor to soak
                mu = kernel.params.vehicle.mu
                r = dict(track=name, kernel_mu=mu, kernel_empty=True, kernel_build_s=round(build_s, 1),
                         cells_per_metre=args.cells_per_metre, modes=args.modes, live=args.live)
                runs.append(r)
                print(json.dumps(r) if args.json else f"{name:11} {mu:9.3f} kernel empty", flush=True)
                continue
            if args.standstill_probe and scale == 1.0:
                r = _standstill_probe(track, kernel, args.standstill_probe, args.seed)
                r.update(track=name, kernel_mu=kernel.params.vehicle.mu)
                print(json.dumps(r), flush=True)
            for agent in AGENTS if args.steps else ():
                r = run_soak(track, kernel, SoakConfig(steps=args.steps, agent=agent, mu_scale=scale, seed=args.seed))
                r.update(track=name, kernel_build_s=round(build_s, 1), cells_per_metre=args.cells_per_metre,
                         modes=args.modes, live=args.live, kernel_safe_states=kernel.stats["safe_states"])
                runs.append(r)
                if args.json:
                    print(json.dumps(r), flush=True)
                else:
                    spl = r["stops_per_lap"]
                    print(f"{name:11} {r['kernel_mu']:9.3f} {r['floor_mu']:8.3f} {agent:11} {r['steps']:7d} "
                          f"{r['contacts']:8d} {r['stops']:6d} {r['restarts']:8d} {r['max_stop_s']:10.1f} "
                          f"{r['stops_with_moving_mode']:7d} {r['max_move_off_s']:10.1f} {r['stops_unfinished']:10d} "
                          f"{r['laps']:7.1f} {'-' if spl is None else f'{spl:.2f}':>9} {r['mean_speed']:6.2f} "
                          f"{r['wall_s']:6.1f}", flush=True)
    return 1 if any(r.get("contacts") for r in runs) else 0


def _standstill_probe(track, kernel, n: int, seed: int) -> dict:
    """``n`` standstill states near the centerline (±0.5 m, heading ±1 rad, wheels straight or at a random
    steering) where the kernel vouches a moving mode; each supervised once, the agent asking a random steering
    and a speed in (0, top]. Counts the decisions that stop the car, and those where a vouched moving mode
    also passes the supervisor's mode check (the first few kept as examples)."""
    rng = np.random.default_rng(seed)
    mask, line, top = moving_modes_mask(kernel), track.centerline, kernel.params.speed
    supervisor = make_supervisor(track, kernel)
    tried = stops = stops_with_safe_moving_mode = 0
    examples = []
    while tried < n:
        s = rng.uniform(0.0, line.length)
        x, y = line.point_at(s)
        x, y, yaw = x + rng.uniform(-0.5, 0.5), y + rng.uniform(-0.5, 0.5), line.heading_at(s) + rng.uniform(-1.0, 1.0)
        steer0 = float(rng.choice([0.0, rng.uniform(-0.4, 0.4)]))
        vouched = kernel.safe_modes(x, y, yaw, steer0, 0.0) & mask
        if not vouched:
            continue
        tried += 1
        state = np.array([x, y, steer0, 0.0, yaw, 0.0, 0.0])
        steer, speed = float(rng.uniform(-0.4, 0.4)), float(rng.uniform(0.05, top))
        supervisor.reset(steer0)
        d = supervisor.supervise(state, steer, speed)
        if d.speed > 0.0:
            continue
        stops += 1
        safe = [m for m in range(kernel.modes) if vouched >> m & 1
                and supervisor.is_mode_safe(state, kernel.mode_steer(m), steer0, kernel.mode_speed(m, 0))]
        if safe:
            stops_with_safe_moving_mode += 1
            if len(examples) < 5:
                examples.append(dict(state=state.tolist(), agent=[steer, speed], decision=[d.steer, d.speed],
                                     safe_moving_modes=safe))
    return dict(standstill_probe=tried, stops=stops, stops_with_safe_moving_mode=stops_with_safe_moving_mode,
                examples=examples)


if __name__ == "__main__":
    sys.exit(main())
