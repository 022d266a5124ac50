"""The soak over a kernel of (steering, speed) modes (issue 12's "live after a stop", issue 14's soak
with speed): the agents choose their speed, the stop keys add up, and from a standstill where the
kernel has a moving mode the supervisor has the car moving again within 2 s of simulated time."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from supsafe.cli.main import main
from supsafe.rl.train_config import speed_kernel_params
from supsafe.safety.kernel import build_kernel
from supsafe.safety.soak import SoakConfig, moving_modes_mask, run_soak, start_speed
from supsafe.safety.supervisor import make_supervisor
from supsafe.sim.simulator import make_simulator
from supsafe.track.generator import generate_track, write_track
from supsafe.track.maps import load_map

TOP = 2.0  # the kernel's top speed [m/s]
MOVE_OFF_S = 2.0  # issue 12's target: moving again within 2 s where the kernel has a moving mode
STOP_KEYS = ("stops", "restarts", "max_stop_s", "stopped_s_total", "stops_with_moving_mode", "max_move_off_s",
             "stops_unfinished", "stops_unfinished_with_moving_mode", "unfinished_stops", "stops_asked_slow",
             "stops_by_fallback")
FALLBACKS = {"none", "pure_pursuit", "nearest_mode", "continue", "stop", "clamped"}


@pytest.fixture(scope="module")
def loop_yaml(tmp_path_factory):
    return write_track(generate_track(20.0, 1.5, 4), tmp_path_factory.mktemp("loop") / "loop")[0]


@pytest.fixture(scope="module")
def loop(loop_yaml):
    return load_map(loop_yaml)


@pytest.fixture(scope="module")
def speed_kernel(loop):
    # Coarse, so the build takes seconds: 20 cells/m, 5 steering modes, 31 headings, 2 speed levels. A live
    # kernel (the default) is empty this coarse on this loop (also at 63 headings, 9 modes or 40 cells/m with 31
    # headings), so these tests of the soak's plumbing and of moving off from a certified moving mode use the
    # parking kernel (live=0); the live kernel's soak is bench_soak --max-speed (docs/results.md).
    kernel = build_kernel(loop, params=speed_kernel_params(TOP, 2, cells_per_metre=20, modes=5, headings=31, live=0))
    assert kernel.stats["safe_states"] > 0
    return kernel


def _check_stop_keys(r: dict) -> None:
    for key in STOP_KEYS:
        assert key in r, key
    assert r["restarts"] + r["stops_unfinished"] == r["stops"]
    assert 0 <= r["stops_with_moving_mode"] <= r["stops"]
    assert r["stops_unfinished_with_moving_mode"] <= min(r["stops_unfinished"], r["stops_with_moving_mode"])
    assert 0.0 <= r["max_stop_s"] <= r["stopped_s_total"] + 1e-9
    assert r["max_move_off_s"] <= r["max_stop_s"] + 1e-9
    assert r["max_stop_s"] <= r["episode_steps"] * 0.1 + 1e-9
    assert (r["stopped_s_total"] == 0.0) == (r["stops"] == 0)
    assert len(r["unfinished_stops"]) <= r["stops_unfinished"]
    # Every stop has the fallback that stopped it; a stop is a speed command of 0, never the agent's own action.
    assert sum(r["stops_by_fallback"].values()) == r["stops"] and set(r["stops_by_fallback"]) <= FALLBACKS
    assert "none" not in r["stops_by_fallback"] and "pure_pursuit" not in r["stops_by_fallback"]
    assert 0 <= r["stops_asked_slow"] <= r["stops"]


@pytest.mark.parametrize("agent,mu_scale", [("random", 1.0), ("adversarial", 0.5)])
def test_soak_with_a_speed_kernel_reports_the_stops_consistently(loop, speed_kernel, agent, mu_scale):
    r = run_soak(loop, speed_kernel, SoakConfig(steps=3000, cars=8, agent=agent, mu_scale=mu_scale, seed=1))
    assert r["speed_modes"] and r["top_speed"] == TOP and r["kernel_speeds"] == 2
    assert r["floor_mu"] == pytest.approx(r["kernel_mu"] * mu_scale)
    assert r["steps"] == 3000 and r["contacts"] == 0 and r["sim_collisions"] == 0
    assert r["interventions"] > 0
    _check_stop_keys(r)
    assert r["distance_m"] > 0 and r["laps"] == pytest.approx(r["distance_m"] / loop.centerline.length, abs=1e-3)
    assert 0.0 < r["mean_speed"] <= TOP
    if r["stops"]:
        assert r["stops_per_lap"] == pytest.approx(r["stops"] / r["laps"], rel=1e-3)


def test_random_agent_chooses_its_speed(loop, speed_kernel):
    # Random speeds in [0, top]: well below the top on average; the adversarial agent asks for the top.
    r = run_soak(loop, speed_kernel, SoakConfig(steps=800, cars=4, agent="random", seed=2))
    assert r["mean_speed"] < 0.8 * TOP


def test_constant_speed_kernel_keeps_its_stop_rule(loop):
    # A constant-speed kernel has no stopped bin: a stopped car restarts elsewhere, as before.
    kernel = build_kernel(loop, "robust")  # coarser constant-speed kernels are empty on this loop
    r = run_soak(loop, kernel, SoakConfig(steps=1000, cars=4, agent="adversarial", mu_scale=0.33))
    assert not r["speed_modes"] and r["contacts"] == 0
    assert r["restarts"] == r["stops_unfinished"] == r["stops_with_moving_mode"] == 0
    assert r["stopped_s_total"] == 0.0 and r["unfinished_stops"] == []
    assert moving_modes_mask(kernel) == 0 and start_speed(kernel) == kernel.params.speed


def _standstills(loop, kernel, n: int, rng) -> list:
    """7-D standstill states near the centerline, roughly aligned, where the kernel has a moving mode."""
    mask = moving_modes_mask(kernel)
    line = loop.centerline
    out = []
    while len(out) < n:
        s = rng.uniform(0.0, line.length)
        x, y = line.point_at(s)
        yaw = line.heading_at(s) + rng.uniform(-0.3, 0.3)
        x, y = x + rng.uniform(-0.15, 0.15), y + rng.uniform(-0.15, 0.15)
        if kernel.safe_modes(x, y, yaw, 0.0, 0.0) & mask:
            out.append(np.array([x, y, 0.0, 0.0, yaw, 0.0, 0.0]))
    return out


def _seconds_to_move_off(loop, kernel, state, steer: float, speed: float, limit_s: float = 5.0) -> float:
    """Simulated seconds from a forced standstill until the supervised car moves (|v| >= 0.05 m/s)."""
    supervisor = make_supervisor(loop, kernel)
    sim = make_simulator(loop)
    sim.reset(0, state, 0.0)
    t = 0.0
    while t < limit_s:
        s = sim.state(0)
        if abs(s[3]) >= 0.05:
            return t
        d = supervisor.supervise(s, steer, speed)
        sim.step(np.array([[d.steer, d.speed]]), 10)
        t += 0.1
    return math.inf


def test_moves_off_from_a_standstill_within_two_seconds(loop, speed_kernel):
    rng = np.random.default_rng(5)
    for state in _standstills(loop, speed_kernel, 8, rng):
        # an agent asking to go at the top speed, straight or turning
        for steer in (0.0, float(rng.uniform(-0.4, 0.4))):
            assert _seconds_to_move_off(loop, speed_kernel, state, steer, TOP) <= MOVE_OFF_S, state


def test_cli_soak_with_max_speed_and_a_speed_kernel_file(loop_yaml, loop, speed_kernel, tmp_path, capsys):
    path = tmp_path / "loop.kernel"
    speed_kernel.save(str(path))
    assert main(["soak", "--map", str(loop_yaml), "--kernel", str(path), "--steps", "400", "--cars", "4",
                 "--mu-scale", "0.5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["speed_modes"] and r["steps"] == 400 and r["contacts"] == 0
    _check_stop_keys(r)
    # --speeds/--mu build a kernel, not with a file (refused before the file is loaded)
    assert main(["soak", "--map", str(loop_yaml), "--kernel", str(path), "--max-speed", "2", "--mu", "0.5",
                 "--steps", "10"]) == 2
    assert "not with --kernel FILE" in capsys.readouterr().err
    assert main(["soak", "--map", str(loop_yaml), "--speeds", "3", "--steps", "10"]) == 2
    assert "give --max-speed too" in capsys.readouterr().err
