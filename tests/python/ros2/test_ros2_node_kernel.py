"""The node's kernel parameters (max_speed, speeds, mu, modes; 0: not set): checked with the others, built
into the car kernel's parameters, and over a kernel of speed modes the car drives at its top speed. Without
ROS: build_session is the node's set-up."""

from __future__ import annotations

import pytest

from supsafe.errors import SupsafeError
from supsafe.online import car
from supsafe.ros2.node import DEFAULTS, build_session, car_kernel_settings


@pytest.fixture(scope="module")
def speed_kernel_file(tmp_path_factory) -> str:
    """A tiny kernel of speed modes of lab17 (a parking kernel of 10 cells/m, 3 steering levels, 2 speeds: a
    few seconds; a live one needs 40 cells/m, a 30+ s build)."""
    from supsafe.safety.kernel_cache import get_kernel
    from supsafe.track.maps import load_map

    params = car.car_kernel_params("robust", max_speed=2.0, speeds=2, modes=3)
    params.cells_per_metre, params.live = 10.0, 0
    _, info = get_kernel(load_map("lab17"), params, cache_dir=tmp_path_factory.mktemp("kernels"))
    return str(info["path"])


def test_the_kernel_parameters_are_off_by_default():
    assert {k: DEFAULTS[k] for k in ("max_speed", "speeds", "mu", "modes")} == {
        "max_speed": 0.0, "speeds": 0, "mu": 0.0, "modes": 0}
    assert car_kernel_settings(DEFAULTS) == {"max_speed": None, "speeds": None, "mu": None, "modes": None}


@pytest.mark.parametrize("params, message", [
    ({"max_speed": -1.0}, "max_speed must be a number >= 0"),
    ({"speeds": 1, "max_speed": 3.0}, r"speeds must be 0 \(not set\) or an integer >= 2"),
    ({"speeds": 4}, "set max_speed too"),
    ({"modes": -3}, "modes must be 0"),
    ({"kernel": "k.kernel", "modes": 5}, "a kernel file holds its own"),
    ({"max_speed": 3.0, "speed": 1.5}, "the car drives at max_speed"),
    ({"max_speed": 3.0, "kernel_profile": "paper"}, "robust"),
])
def test_bad_kernel_parameters_are_refused_before_the_kernel(params, message, monkeypatch):
    monkeypatch.setattr(car, "car_supervisor", lambda *a, **kw: pytest.fail("built a kernel"))
    with pytest.raises(SupsafeError, match=message):
        build_session("train", {"map": "lab17", "out_dir": "", **params})


def test_the_parameters_reach_the_car_kernel(monkeypatch):
    seen = {}
    real = car.car_supervisor

    def recording(track, **kw):
        seen.update(kw)
        return real(track, profile="paper")  # builds in a tenth of a second; the parameters are what is checked

    monkeypatch.setattr(car, "car_supervisor", recording)
    build_session("train", {"map": "lab17", "out_dir": "", "max_speed": 3.0, "speeds": 6, "mu": 0.4, "modes": 5})
    p = seen["kernel_parameters"]
    assert (p.speeds, p.speed, p.modes, p.to_dict()["profile"]) == (6, 3.0, 5, "robust")
    assert p.vehicle.mu == pytest.approx(0.4) and p.vehicle.m == pytest.approx(3.47)  # the car's model
    build_session("train", {"map": "lab17", "out_dir": "", "modes": 13})
    assert (seen["kernel_parameters"].speeds, seen["kernel_parameters"].modes) == (1, 13)


def test_over_a_kernel_of_speed_modes_the_car_drives_at_its_top(speed_kernel_file):
    session = build_session("train", {"map": "lab17", "out_dir": "", "kernel": speed_kernel_file})
    assert session.trainer.supervisor.speed_modes and session.trainer.config.speed == pytest.approx(2.0)
    build_session("train", {"map": "lab17", "out_dir": "", "kernel": speed_kernel_file, "max_speed": 2.0})
    with pytest.raises(SupsafeError, match="not a kernel of speed modes up to 3"):
        build_session("train", {"map": "lab17", "out_dir": "", "kernel": speed_kernel_file, "max_speed": 3.0})


def test_over_a_constant_speed_kernel_the_car_drives_at_its_speed(tmp_path):
    # a narrow map's chosen kernel may certify less than the default 2 m/s: the node drives (and says)
    # the kernel's speed; another given speed is refused
    from supsafe.safety.kernel import kernel_params
    from supsafe.safety.kernel_cache import get_kernel
    from supsafe.track.maps import load_map

    _, info = get_kernel(load_map("lab17"), kernel_params("robust", speed=1.5), cache_dir=tmp_path)
    session = build_session("train", {"map": "lab17", "out_dir": "", "kernel": str(info["path"])})
    assert not session.trainer.supervisor.speed_modes and session.trainer.config.speed == pytest.approx(1.5)
    with pytest.raises(SupsafeError, match="parameter speed 1: the kernel certifies 1.5 m/s only"):
        build_session("train", {"map": "lab17", "out_dir": "", "kernel": str(info["path"]), "speed": 1.0})
