"""The soak (supsafe.safety.soak) and its independent contact check (supsafe.safety.footprint_check):
a short soak on lab17 with both agents touches no wall, the same soak without the supervisor does,
and the check agrees with hand-made poses and with the simulator's own footprint test."""

import json
import math

import numpy as np
import pytest

import supsafe.cli.soak as soak_cli
from supsafe import _core
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.safety.footprint_check import FootprintChecker
from supsafe.safety.soak import KernelStarts, SoakConfig, run_soak
from supsafe.sim.simulator import make_simulator
from supsafe.track.maps import load_map

CAR = _core.VehicleParams()


@pytest.fixture(scope="module")
def track():
    return load_map("lab17")


@pytest.fixture(scope="module")
def kernel(track):
    return _core.ViabilityKernel.build(track.grid, _core.KernelParams.robust())


@pytest.fixture(scope="module")
def checker(track):
    return FootprintChecker.for_map(track, CAR)


@pytest.mark.parametrize("agent", ["random", "adversarial"])
def test_supervised_soak_touches_no_wall(track, kernel, agent):
    r = run_soak(track, kernel, SoakConfig(steps=10_000, agent=agent, seed=3))
    assert r["steps"] == 10_000 and r["physics_steps"] == 100_000
    assert r["contacts"] == 0 and r["contact_poses"] == []
    assert r["sim_collisions"] == 0
    assert r["interventions"] > 0  # the agents do push the car at the walls
    for key in ("no_safe_action", "stops", "wall_s", "episodes"):
        assert key in r


@pytest.mark.parametrize("agent", ["random", "adversarial"])
def test_without_the_supervisor_the_check_finds_contacts(track, kernel, checker, agent):
    r = run_soak(track, kernel, SoakConfig(steps=2000, agent=agent, supervised=False))
    assert r["contacts"] > 0 and r["interventions"] == 0
    # Every contact the check reports is a pose the simulator's own test calls a collision too.
    sim = make_simulator(track)
    for c in r["contact_poses"]:
        assert checker.contact(*c["pose"])
        assert sim.collides_at(*c["pose"])


def test_reality_profile_and_low_friction_run(track, kernel):
    r = run_soak(track, kernel, SoakConfig(steps=400, cars=4, profile="reality", agent="adversarial"))
    assert r["contacts"] == 0 and r["profile"] == "reality"
    r = run_soak(track, kernel, SoakConfig(steps=2000, mu_scale=0.33, agent="adversarial"))
    assert r["contacts"] == 0 and r["mu_scale"] == 0.33


def _wall_face(track):
    """A free cell whose right neighbour is occupied: (x of the wall's face, y of the row's centre)."""
    free = np.asarray(track.grid.free_cells)
    r = track.grid.resolution
    ox, oy, _ = track.grid.origin
    dist = track.grid.distance_field
    for j in range(free.shape[0]):
        for i in range(free.shape[1] - 12):
            # a long run of free cells ending in a wall with a straight face above and below
            if free[j, i:i + 11].all() and not free[j - 8:j + 9, i + 11].any() and free[j - 8:j + 9, i:i + 11].all() \
                    and dist[j, i] > 0.3:
                return ox + (i + 11) * r, oy + (j + 0.5) * r
    raise AssertionError("no straight wall face in lab17")


def test_hand_made_poses(track, checker):
    face_x, y = _wall_face(track)
    half = CAR.length / 2
    sim = make_simulator(track)
    # facing the wall (+x): the car's front edge is half a length ahead of its centre
    inside = (face_x + 0.05 - half, y, 0.0)
    touching = (face_x + 0.002 - half, y, 0.0)
    clear = (face_x - 0.002 - half, y, 0.0)
    assert checker.contact(*inside) and sim.collides_at(*inside)
    assert checker.contact(*touching)
    assert not checker.contact(*clear) and not sim.collides_at(*clear)
    # turned sideways the same centre is clear by far; a pose off the map or not finite is a contact
    assert not checker.contact(face_x - half, y, math.pi / 2)
    assert checker.contact(1e6, 1e6, 0.0) and checker.contact(1e300, -1e300, 0.0)
    assert checker.contact(math.nan, y, 0.0) and checker.contact(face_x - half, y, math.inf)
    got = checker.contacts(np.array([inside, touching, clear]))
    assert got.tolist() == [True, True, False]


def test_check_agrees_with_the_simulator_on_random_poses(track, checker):
    g = track.grid
    ox, oy, _ = g.origin
    rng = np.random.default_rng(7)
    n = 3000
    poses = np.column_stack([rng.uniform(ox, ox + g.nx * g.resolution, n),
                             rng.uniform(oy, oy + g.ny * g.resolution, n), rng.uniform(-4, 4, n)])
    sim = make_simulator(track)
    assert checker.contacts(poses).tolist() == [sim.collides_at(*p) for p in poses]


def test_starts_are_inside_the_kernel_and_clear(track, kernel, checker):
    states = KernelStarts(kernel, checker, 2.0).draw(200, np.random.default_rng(0))
    assert states.shape == (200, 7)
    assert kernel.is_safe_many(states[:, [0, 1, 4, 2]]).all()
    assert not checker.contacts(states[:, [0, 1, 4]]).any()
    assert (states[:, 3] == 2.0).all()


def test_config_is_checked():
    for bad in (dict(agent="nice"), dict(profile="mars"), dict(steps=0), dict(mu_scale=0.0)):
        with pytest.raises(SupsafeError):
            SoakConfig(**bad).validate()


def test_cli_json(track, kernel, tmp_path, capsys):
    path = tmp_path / "lab17.kernel"
    kernel.save(str(path))
    assert main(["soak", "--map", "lab17", "--kernel", str(path), "--steps", "800", "--agent", "adversarial",
                 "--sim-profile", "nominal", "--mu-scale", "0.5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("steps", "contacts", "interventions", "no_safe_action", "stops", "wall_s"):
        assert key in r
    assert r["steps"] == 800 and r["contacts"] == 0
    assert main(["soak", "--map", "lab17", "--kernel", str(path), "--steps", "0"]) == 2
    assert "--steps must be a positive integer" in capsys.readouterr().err
    # --modes builds a kernel: refused with a kernel file, and checked like any count.
    assert main(["soak", "--map", "lab17", "--kernel", str(path), "--steps", "10", "--modes", "5"]) == 2
    assert "a kernel file (--kernel) holds its own parameters" in capsys.readouterr().err
    assert main(["soak", "--map", "lab17", "--steps", "10", "--modes", "zero"]) == 2
    assert "--modes" in capsys.readouterr().err


def test_cli_modes_reach_the_kernel(monkeypatch):
    seen = {}

    def fake_run_soak(track_map, kernel, config, *, kernel_profile, kernel_params):
        seen["params"] = kernel_params
        return {"steps": 1, "physics_steps": 1, "contacts": 0, "interventions": 0, "no_safe_action": 0, "stops": 0,
                "wall_s": 0.0, "speed_modes": False}

    monkeypatch.setattr(soak_cli, "run_soak", fake_run_soak)
    assert main(["soak", "--map", "lab17", "--steps", "10", "--modes", "5", "--json"]) == 0
    assert seen["params"].modes == 5 and seen["params"].speeds == 1
