"""How fast the supervisor lets a car lap that always asks for the top speed along pure pursuit's
line (issue 12: speed-choosing agents against the constant 2 m/s agents' lap time).

    PYTHONPATH=python:build/python python3 benchmarks/bench_speed_ceiling.py MAP [MAP ...]
        [--max-speed 6] [--ask V] [--modes 7] [--cells-per-metre 30] [--laps 3] [--json OUT]

MAP is a map yaml, a shipped map name or a paper track (aut, esp, gbr, mco from ../shared/maps).
The speed kernel is the speed study's (``supsafe reproduce speed``: 7 steering levels, 30 cells/m, a
level per 0.5 m/s), fetched from or built into the kernel cache (SUPSAFE_CACHE_DIR). The "agent"
steers as pure pursuit does and asks for ``--ask`` m/s (default: the top) at every step; the
supervisor checks each action as in training and substitutes where it must. Test laps start spread
over the track (as ``supsafe evaluate``'s). Printed per map: completed laps, lap time, mean and top
speed, crashes, interventions per lap, and the same laps at a constant 2 m/s without the supervisor
(pure pursuit alone) for the ratio. It is not an agent's result: an agent is tested with the
supervisor removed. It says what the kernel certifies along the line, i.e. how much of the lap-time
target (0.55 × the constant-speed agents') the supervisor leaves to learn.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from supsafe import _core
from supsafe.rl.evaluation import EvalConfig, run_laps, summarise
from supsafe.rl.train_config import speed_kernel_params
from supsafe.safety.kernel_cache import get_kernel
from supsafe.sim.env import F1TenthEnv
from supsafe.track.maps import load_map

REPO = Path(__file__).resolve().parents[1]
PAPER = {n: REPO.parent / "shared" / "maps" / n / f"{n}.yaml" for n in ("aut", "esp", "gbr", "mco")}
KEYS = ("completed", "laps", "lap_time_s", "mean_speed_m_s", "max_speed_m_s", "crashes", "interventions_per_lap")


def _laps(track, env, config, ask: float | None, supervisor=None) -> dict:
    base = env.unwrapped
    pure_pursuit = _core.PurePursuit(track.centerline)
    top = float(base.speed_range[1]) if ask is not None else None

    def policy(obs):
        s = np.asarray(base.vehicle_state())
        steer = float(np.clip(pure_pursuit.steer(s[0], s[1], s[4]) / float(base.max_steer), -1.0, 1.0))
        return np.array([steer]) if top is None else np.array([steer, 2.0 * ask / top - 1.0])

    metrics = summarise(run_laps(policy, env, track, config, supervisor=supervisor), track.name,
                        with_supervisor=supervisor is not None)
    return {k: metrics[k] for k in KEYS}


def run_map(name: str, args: argparse.Namespace) -> dict:
    track = load_map(PAPER.get(name, name), require_centerline=True)
    params = speed_kernel_params(args.max_speed, None, None, modes=args.modes, cells_per_metre=args.cells_per_metre)
    kernel, _ = get_kernel(track, params, say=lambda line: print(line, file=sys.stderr, flush=True))
    config = EvalConfig(laps=args.laps)
    ask = args.max_speed if args.ask is None else args.ask
    fast_env = F1TenthEnv(track_map=track, time_limit=None, max_speed=args.max_speed)
    supervised = _laps(track, fast_env, config, ask, _core.Supervisor(kernel, track.centerline))
    constant = _laps(track, F1TenthEnv(track_map=track, time_limit=None), config, None)
    ratio = (supervised["lap_time_s"] / constant["lap_time_s"]
             if supervised["lap_time_s"] and constant["lap_time_s"] else None)
    return {"map": track.name, "max_speed": args.max_speed, "ask": ask, "supervised_top_speed": supervised,
            "pure_pursuit_2ms": constant, "lap_time_ratio": ratio}


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("maps", nargs="+", metavar="MAP")
    parser.add_argument("--max-speed", type=float, default=6.0)
    parser.add_argument("--ask", type=float, default=None, help="the speed asked for [m/s] (default: the top)")
    parser.add_argument("--modes", type=int, default=7)
    parser.add_argument("--cells-per-metre", type=float, default=30.0)
    parser.add_argument("--laps", type=int, default=3)
    parser.add_argument("--json", default=None, metavar="OUT")
    args = parser.parse_args(argv)
    rows = []
    for name in args.maps:
        row = run_map(name, args)
        rows.append(row)
        s, c = row["supervised_top_speed"], row["pure_pursuit_2ms"]
        ratio = "n/a" if row["lap_time_ratio"] is None else f"{row['lap_time_ratio']:.2f}"
        print(f"{row['map']:<8} supervised, asking {row['ask']:g} m/s: {s['completed']}/{s['laps']} laps, "
              f"{_num(s['lap_time_s'])} s, mean {_num(s['mean_speed_m_s'])} m/s, top {_num(s['max_speed_m_s'])} m/s, "
              f"{s['crashes']} crashes, {s['interventions_per_lap']:.0f} interventions/lap | pure pursuit at 2 m/s: "
              f"{_num(c['lap_time_s'])} s | ratio {ratio}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
