"""--kernel, --max-speed, --speeds, --mu and --modes on `supsafe ros2` and `supsafe bench`: in the help, checked
before any work (one error line), and handed on to the node's parameters and the benchmarks' kernels."""

from __future__ import annotations

import json

import pytest

from supsafe.cli.main import build_parser, main

KERNEL_OPTIONS = ("--kernel", "--kernel-profile", "--max-speed", "--speeds", "--mu", "--modes")


@pytest.fixture(scope="module")
def speed_kernel_file(tmp_path_factory) -> str:
    """A tiny kernel of speed modes of lab17 (a parking kernel of 10 cells/m, 3 steering levels, 2 speeds: a
    few seconds; a live one needs 40 cells/m, a 30+ s build)."""
    from supsafe.online.car import car_kernel_params
    from supsafe.safety.kernel_cache import get_kernel
    from supsafe.track.maps import load_map

    params = car_kernel_params("robust", max_speed=2.0, speeds=2, modes=3)
    params.cells_per_metre, params.live = 10.0, 0
    _, info = get_kernel(load_map("lab17"), params, cache_dir=tmp_path_factory.mktemp("kernels"))
    return str(info["path"])


def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize("command", [("ros2", "train"), ("ros2", "drive"), ("ros2", "wiretest"),
                                     ("bench", "supervisor"), ("bench", "online")])
def test_every_command_with_a_map_takes_the_kernel_options(capsys, command):
    rc, out, _ = _cli(capsys, *command, "--help")
    assert rc == 0
    for option in KERNEL_OPTIONS:
        assert option in out, (command, option)


def test_ros2_kernel_options_become_node_parameters(capsys, monkeypatch):
    from supsafe.ros2 import node

    seen = {}
    monkeypatch.setattr(node, "run_node", lambda role, overrides, ros_args=None: seen.update(overrides) or 0)
    rc, _, err = _cli(capsys, "ros2", "train", "--map", "lab17", "--max-speed", "3", "--speeds", "6", "--mu", "0.4",
                      "--modes", "5")
    assert rc == 0, err
    assert {k: seen[k] for k in ("map", "max_speed", "speeds", "mu", "modes")} == {
        "map": "lab17", "max_speed": 3.0, "speeds": 6, "mu": 0.4, "modes": 5}
    seen.clear()
    assert _cli(capsys, "ros2", "drive", "--agent", "a.pt", "--kernel", "k.kernel")[0] == 0
    assert seen["kernel"] == "k.kernel" and "max_speed" not in seen and "modes" not in seen


@pytest.mark.parametrize("argv, message", [
    (["--speeds", "4"], "--max-speed"),
    (["--mu", "0.5"], "--max-speed"),
    (["--max-speed", "-1"], "--max-speed must be a positive number"),
    (["--modes", "0"], "--modes must be a positive integer"),
])
def test_bad_kernel_options_are_one_line_before_any_work(capsys, monkeypatch, argv, message):
    from supsafe.ros2 import node
    from supsafe.ros2.dds import wiretest

    def started(*a, **kw):
        raise AssertionError("started")

    monkeypatch.setattr(node, "run_node", started)
    monkeypatch.setattr(wiretest, "run_wiretest", started)
    for command in (["ros2", "train"], ["ros2", "wiretest"]):
        rc, _, err = _cli(capsys, *command, *argv)
        assert rc != 0 and message in err and len(err.strip().splitlines()) == 1, (command, err)


def test_wiretest_hands_the_kernel_to_the_node(capsys, monkeypatch):
    from supsafe.ros2 import dds
    from supsafe.ros2.dds import wiretest

    seen = {}

    def fake(seconds, **kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(dds, "dds_available", lambda: True)
    monkeypatch.setattr(wiretest, "run_wiretest", fake)
    with pytest.raises(SystemExit):
        main(["ros2", "wiretest", "--max-speed", "2", "--modes", "9"])
    assert seen["kernel_profile"] == "robust"  # --max-speed: the paper default has no speed modes
    assert seen["node_params"]["max_speed"] == 2.0 and seen["node_params"]["modes"] == 9


def _bench_args(*argv):
    return build_parser().parse_args(["bench", *argv])


def test_bench_supervisor_builds_the_kernel_the_options_say():
    from supsafe.bench.supervisor import bench_kernel_params
    from supsafe.errors import SupsafeError

    p = bench_kernel_params(_bench_args("supervisor", "--max-speed", "3", "--speeds", "6", "--mu", "0.4",
                                        "--modes", "5"))
    assert (p.speeds, p.speed, p.modes, p.to_dict()["profile"]) == (6, 3.0, 5, "robust")
    assert p.vehicle.mu == pytest.approx(0.4)
    p = bench_kernel_params(_bench_args("supervisor", "--modes", "7"))
    assert (p.speeds, p.modes) == (1, 7)
    assert bench_kernel_params(_bench_args("supervisor", "--kernel-profile", "paper")).to_dict()["profile"] == "paper"
    with pytest.raises(SupsafeError, match="robust"):
        bench_kernel_params(_bench_args("supervisor", "--kernel-profile", "paper", "--max-speed", "3"))


def test_bench_supervisor_times_a_kernel_of_speed_modes(capsys, speed_kernel_file):
    rc, out, err = _cli(capsys, "bench", "supervisor", "--map", "lab17", "--kernel", speed_kernel_file,
                        "--calls", "2000", "--python-calls", "200", "--json")
    assert rc == 0, err
    figures = json.loads(out.strip().splitlines()[-1])
    assert (figures["speeds"], figures["max_speed"]) == (2, 2.0)
    assert figures["cpp_calls"] == 2000 and figures["python_median_us"] > 0
    given = ("bench", "supervisor", "--map", "lab17", "--kernel", speed_kernel_file)
    rc, _, err = _cli(capsys, *given, "--max-speed", "3")
    assert rc != 0 and "not 3" in err
    rc, _, err = _cli(capsys, *given, "--modes", "5")
    assert rc != 0 and "holds its own" in err


def test_bench_online_car_kernel():
    from supsafe.bench.online import car_kernel_parameters
    from supsafe.errors import SupsafeError

    p = car_kernel_parameters(_bench_args("online", "--max-speed", "3", "--mu", "0.3", "--modes", "5"))
    assert (p.speeds, p.speed, p.modes) == (6, 3.0, 5) and p.vehicle.mu == pytest.approx(0.3)
    assert p.vehicle.m == pytest.approx(3.47)  # the car's model, not the simulator's
    assert car_kernel_parameters(_bench_args("online", "--kernel", "k.kernel")) is None
    with pytest.raises(SupsafeError, match="holds its own"):
        car_kernel_parameters(_bench_args("online", "--kernel", "k.kernel", "--modes", "5"))
