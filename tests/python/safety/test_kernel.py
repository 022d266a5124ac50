"""Viability kernel from Python: the fast build equals the naive numpy reference bit for bit, the
exports, the façade's errors and the `supsafe kernel` CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from reference_kernel import kernel_array, reference_kernel

from supsafe import _core
from supsafe.cli.main import main
from supsafe.errors import SupsafeError
from supsafe.safety.kernel import (
    build_kernel,
    export_npz,
    kernel_params,
    kernel_summary,
    load_kernel,
    plot_kernel,
    read_kernel,
)
from supsafe.track.maps import load_map

RES = 0.05
ORIGIN = (-1.0, 2.0, 0.0)


def _grid(free: np.ndarray, origin=ORIGIN) -> _core.OccupancyGrid:
    """free is indexed [j, i] (row 0 at the origin)."""
    return _core.OccupancyGrid(np.ascontiguousarray(free), RES, origin)


def _frame(free: np.ndarray) -> np.ndarray:
    free[:2, :] = free[-2:, :] = False
    free[:, :2] = free[:, -2:] = False
    return free


def _xy(f: np.ndarray):
    jj, ii = np.mgrid[0 : f.shape[0], 0 : f.shape[1]]
    return (ii + 0.5) * RES, (jj + 0.5) * RES


def ring(outer=8.0, width=2.6) -> _core.OccupancyGrid:
    """A square loop: corridors `width` wide around a central block."""
    n = round(outer / RES)
    f = np.ones((n, n), bool)
    x, y = _xy(f)
    f &= ~((x > width) & (x < outer - width) & (y > width) & (y < outer - width))
    return _grid(_frame(f))


def open_square(side=6.0) -> _core.OccupancyGrid:
    n = round(side / RES)
    return _grid(_frame(np.ones((n, n), bool)))


def sbend(w=7.0, h=6.6, corridor=2.6) -> _core.OccupancyGrid:
    """A loop whose top corridor is an S-bend: its two walls follow the same sine."""
    f = np.ones((round(h / RES), round(w / RES)), bool)
    x, y = _xy(f)
    wave = 0.5 * np.sin(x / w * 2 * np.pi)
    f &= y < h - 0.6 + wave
    f &= ~((x > corridor) & (x < w - corridor) & (y > corridor) & (y < h - 0.6 - corridor + wave))
    return _grid(_frame(f))


def dead_end(side=6.0, spur=1.6, width=1.4) -> _core.OccupancyGrid:
    """A room with a corridor `width` wide that ends in a wall after `spur` metres."""
    f = np.zeros((round(side / RES), round((side + spur) / RES)), bool)
    x, y = _xy(f)
    f |= x < side
    f |= np.abs(y - side / 2) < width / 2
    return _grid(_frame(f))


def all_occupied() -> _core.OccupancyGrid:
    return _grid(np.zeros((40, 50), bool))


# Coarse parameters: the numpy reference iterates over every table item on whole arrays.
REF_PARAMS = {
    "robust": dict(cells_per_metre=10, headings=32, modes=5, heading_splits=1, intermediate_points=2),
    "paper": dict(cells_per_metre=10, headings=24),
}


def _assert_equals_reference(grid, profile: str, nontrivial: bool = True, params: dict | None = None) -> None:
    params = REF_PARAMS[profile] if params is None else params
    k = build_kernel(grid, profile, threads=2, **params)
    ref, sweeps = reference_kernel(k.drivable_array(), k.footprint_array(), k.successor_table())
    fast = kernel_array(k)
    assert fast.shape == ref.shape == (k.nx, k.ny, k.headings, k.actuator_bins)
    assert np.array_equal(fast, ref), f"{np.sum(fast != ref)} states differ"
    # In-place (Gauss–Seidel) sweeps see this sweep's removals already: never more sweeps than the
    # reference's Jacobi iteration, and the same fixed point.
    assert 1 <= k.stats["iterations"] <= sweeps
    if nontrivial:
        assert 0 < k.stats["safe_states"] < k.stats["drivable_states"]
    k1 = build_kernel(grid, profile, threads=1, **params)
    assert np.array_equal(kernel_array(k1), fast)


# (map, profile, kernel is neither empty nor everything): at these coarse cells (10 cm) and bins the
# robust kernel survives only where there is room to circle, so its loops come out empty — the
# equality still covers every sweep of their collapse.
SYNTHETIC = [
    (ring, "paper", True),
    (lambda: ring(6.0, 2.0), "robust", False),
    (sbend, "paper", True),
    (lambda: sbend(6.0, 5.6, 2.2), "robust", False),
    (dead_end, "paper", True),
    (dead_end, "robust", True),
    (open_square, "robust", True),
]


@pytest.mark.parametrize(
    "make,profile,nontrivial",
    SYNTHETIC,
    ids=["ring-paper", "ring-robust", "sbend-paper", "sbend-robust", "dead_end-paper", "dead_end-robust",
         "open-robust"],
)
def test_fast_build_equals_reference_on_synthetic_tracks(make, profile, nontrivial):
    _assert_equals_reference(make(), profile, nontrivial)


@pytest.mark.parametrize("profile,modes", [("paper", 20), ("robust", 17)])
def test_fast_build_equals_reference_with_more_than_16_modes(profile, modes):
    # The builder remembers per word a bit per mode: more than 16 modes must not spill over. (Robust:
    # 17 steering bins per heading, so fewer headings keep the reference quick; its kernel then
    # collapses, and the equality covers every sweep of that.)
    if profile == "paper":
        _assert_equals_reference(dead_end(), profile, True, dict(REF_PARAMS[profile], modes=modes))
    else:
        _assert_equals_reference(open_square(4.0), profile, False, dict(REF_PARAMS[profile], modes=modes, headings=16))


@pytest.mark.parametrize("profile", ["robust", "paper"])
def test_fast_build_equals_reference_on_a_real_track_crop(shared_dir, profile):
    track = load_map(shared_dir / "maps" / "aut" / "aut.yaml")
    free = track.free  # [j, i]
    j0, i0 = 300, 380  # a hairpin of the AUT track, 6 m x 6 m
    crop = free[j0 : j0 + 120, i0 : i0 + 120]
    ox, oy, oyaw = track.origin
    grid = _core.OccupancyGrid(np.ascontiguousarray(crop), track.resolution, (ox + i0 * RES, oy + j0 * RES, oyaw))
    # A crop has no complete lap, so the kernel may be empty: the equality still checks every sweep.
    _assert_equals_reference(grid, profile, nontrivial=False)


def test_safe_array_is_indexed_from_the_map_origin():
    grid = dead_end()
    k = build_kernel(grid, "paper", cells_per_metre=10, headings=24)
    safe = k.safe
    assert safe.shape == (k.nx, k.ny, k.headings) and safe.dtype == bool
    i, j, h = map(int, np.argwhere(safe)[len(np.argwhere(safe)) // 2])
    ox, oy, _ = grid.origin
    x, y = ox + (i + 0.5) * k.cell_size, oy + (j + 0.5) * k.cell_size
    assert k.is_safe(x, y, k.heading_center(h))
    assert grid.is_free(*grid.world_to_cell(x, y))
    assert not safe[0, 0].any()  # the map corner is a wall
    # The robust export: safe for every steering bin = AND over the per-bin arrays.
    r = build_kernel(open_square(), "robust", **REF_PARAMS["robust"])
    per = kernel_array(r)
    assert np.array_equal(r.safe, per.all(axis=3))


def test_lookups_reject_off_grid_and_non_finite():
    k = build_kernel(open_square(), "robust", **REF_PARAMS["robust"])
    i, j, h, s = map(int, np.argwhere(kernel_array(k))[0])
    x, y = ORIGIN[0] + (i + 0.5) * k.cell_size, ORIGIN[1] + (j + 0.5) * k.cell_size
    steer = k.mode_steer(s)
    assert k.is_safe(x, y, k.heading_center(h), steer)
    assert k.safe_modes(x, y, k.heading_center(h), steer) != 0
    assert not k.is_safe(math.nan, y, 0.0, 0.0)
    assert not k.is_safe(x, y, math.inf, 0.0)
    assert not k.is_safe(x, y, 0.0, math.nan)
    assert not k.is_safe(-50.0, -50.0, 0.0, 0.0)
    assert k.locate(-50.0, -50.0, 0.0) is None
    poses = np.array([[x, y, k.heading_center(h), steer], [math.nan, y, 0, 0], [1e9, 1e9, 0, 0]])
    assert k.is_safe_many(poses).tolist() == [True, False, False]


def test_all_occupied_map_gives_an_empty_kernel(tmp_path, capsys):
    grid = all_occupied()
    for profile in ("robust", "paper"):
        k = build_kernel(grid, profile)
        assert k.empty and k.stats["drivable_states"] == 0
        assert not k.safe.any()
        assert kernel_summary(k)["empty"]
        assert k.audit(grid, samples=100)["samples"] == 0


def test_save_load_round_trip_and_errors(tmp_path):
    grid = open_square()
    k = build_kernel(grid, "robust", **REF_PARAMS["robust"])
    path = tmp_path / "ring.kernel"
    k.save(str(path))
    loaded = load_kernel(path, grid, params=kernel_params("robust", **REF_PARAMS["robust"]))
    assert np.array_equal(kernel_array(loaded), kernel_array(k))
    assert loaded.params == k.params
    assert np.array_equal(read_kernel(path).safe, k.safe)

    with pytest.raises(SupsafeError, match="another map"):
        load_kernel(path, open_square(5.0))
    with pytest.raises(SupsafeError, match=r"other parameters: headings \(32 vs 33\)"):
        load_kernel(path, grid, params=kernel_params("robust", **dict(REF_PARAMS["robust"], headings=33)))
    data = path.read_bytes()
    (tmp_path / "cut.kernel").write_bytes(data[: len(data) // 3])
    with pytest.raises(SupsafeError, match="truncated"):
        load_kernel(tmp_path / "cut.kernel", grid)
    flipped = bytearray(data)
    flipped[-30] ^= 1
    (tmp_path / "flip.kernel").write_bytes(bytes(flipped))
    with pytest.raises(SupsafeError, match="checksum"):
        load_kernel(tmp_path / "flip.kernel", grid)
    other = bytearray(data)
    other[8] = 1  # a file of the format before speed modes
    (tmp_path / "v1.kernel").write_bytes(bytes(other))
    with pytest.raises(SupsafeError, match="format version 1"):
        load_kernel(tmp_path / "v1.kernel", grid)
    (tmp_path / "junk.kernel").write_bytes(b"hello, world, not a kernel")
    with pytest.raises(SupsafeError, match="not a supsafe kernel file"):
        load_kernel(tmp_path / "junk.kernel", grid)
    with pytest.raises(SupsafeError, match="not found"):
        load_kernel(tmp_path / "missing.kernel", grid)


def test_params_errors_name_the_field():
    with pytest.raises(SupsafeError, match="unknown kernel profile"):
        kernel_params("fast")
    with pytest.raises(SupsafeError, match="unknown kernel parameter 'cells'"):
        kernel_params("robust", cells=3)
    with pytest.raises(SupsafeError, match="headings"):
        kernel_params("robust", headings=1)
    with pytest.raises(SupsafeError, match="cells_per_metre"):
        kernel_params("paper", cells_per_metre=-1.0)
    # Changing the transition length keeps the robust profile's footprint check at every step.
    p = kernel_params("robust", transition_time=0.4)
    assert p.intermediate_points == 39
    d = p.to_dict()
    assert d["profile"] == "robust" and d["headings"] == 61 and d["vehicle"]["width"] == 0.31
    assert _core.KernelParams(profile="paper").headings == 41
    with pytest.raises(TypeError):
        _core.KernelParams(nonsense=1)


def test_audit_catches_the_paper_profile_and_passes_robust():
    grid = ring(8.0, 2.5)  # the C++ test's ring: the robust kernel is not empty at these settings
    paper = build_kernel(grid, "paper", cells_per_metre=20)
    r = paper.audit(grid, samples=20000, seed=1)
    assert r["samples"] == 20000 and r["violations"] > 0
    assert r["violation_rate"] == pytest.approx(r["violations"] / r["samples"])
    assert r["examples"].shape[1] == 9
    robust = build_kernel(grid, "robust", cells_per_metre=20, headings=41, modes=5, heading_splits=2)
    assert robust.audit(grid, samples=20000, seed=1)["violations"] == 0


def test_export_and_show(tmp_path):
    grid = dead_end()
    k = build_kernel(grid, "robust", **REF_PARAMS["robust"])
    out = export_npz(k, tmp_path / "k.npz")
    with np.load(out) as z:
        assert np.array_equal(z["safe"], k.safe)
        assert tuple(z["origin"]) == ORIGIN
        assert float(z["cell_size"]) == pytest.approx(0.1)
        assert z["headings"].shape == (k.headings,)
        per = np.unpackbits(z["safe_by_steer"], axis=3, count=k.steer_bins).astype(bool)
        assert np.array_equal(per, kernel_array(k))
    png = plot_kernel(k, grid, tmp_path / "k.png", headings=[0, 45])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SupsafeError, match="not the one"):
        plot_kernel(k, ring(), tmp_path / "x.png")


# ---- CLI ---------------------------------------------------------------------------------------------


def _write_map(tmp_path, grid_free: np.ndarray, name="m"):
    """A map_server yaml + png of a (ny, nx) free array (row 0 at the origin)."""
    from PIL import Image

    img = np.where(grid_free[::-1], 255, 0).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / f"{name}.png")
    (tmp_path / f"{name}.yaml").write_text(
        f"image: {name}.png\nresolution: {RES}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return tmp_path / f"{name}.yaml"


def test_cli_build_audit_export_show(tmp_path, capsys):
    yaml_path = _write_map(tmp_path, np.asarray(open_square().free_cells, bool))
    out = tmp_path / "ring.kernel"
    rc = main(["kernel", "build", str(yaml_path), "-o", str(out), "--profile", "paper",
               "--cells-per-metre", "10", "--headings", "24", "--json"])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(lines[-1])
    for key in ("build_s", "iterations", "states", "safe_fraction", "file_bytes", "peak_rss_mb"):
        assert key in figures
    assert figures["file_bytes"] == out.stat().st_size and 0 < figures["safe_fraction"] < 1
    assert (figures["headings"], figures["cells_per_metre"]) == (24, 10.0)
    assert any(line.startswith("safe:") for line in lines)

    assert main(["kernel", "audit", str(out), "--map", str(yaml_path), "--samples", "500", "--json"]) == 0
    audit = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert audit["samples"] == 500 and "violations" in audit and "violation_rate" in audit

    assert main(["kernel", "export", str(out), "-o", str(tmp_path / "e.npz")]) == 0
    with np.load(tmp_path / "e.npz") as z:
        assert set(["safe", "origin", "cell_size", "headings"]) <= set(z.files)
    assert main(["kernel", "show", str(out), "--map", str(yaml_path), "-o", str(tmp_path / "s.png")]) == 0
    assert (tmp_path / "s.png").stat().st_size > 1000
    capsys.readouterr()


def test_cli_empty_map_and_errors(tmp_path, capsys):
    yaml_path = _write_map(tmp_path, np.zeros((30, 40), bool), name="walls")
    out = tmp_path / "walls.kernel"
    # An empty kernel is an error (issue 12): one line saying why, exit 2, no file written.
    assert main(["kernel", "build", str(yaml_path), "-o", str(out), "--json"]) == 2
    captured = capsys.readouterr()
    assert "is empty: no state of the car fits on the track" in captured.err and not out.exists()
    assert len([line for line in captured.err.splitlines() if line.startswith("supsafe: error")]) == 1
    kernel = _core.ViabilityKernel.build(load_map(yaml_path).grid, _core.KernelParams.robust())
    assert kernel.stats["safe_fraction"] == 0.0
    kernel.save(str(out))

    # Errors are one line on stderr and exit status 2, never a traceback.
    other = _write_map(tmp_path, np.asarray(open_square().free_cells, bool), name="other")
    assert main(["kernel", "audit", str(out), "--map", str(other)]) == 2
    err = capsys.readouterr().err
    assert "another map" in err and "Traceback" not in err
    assert main(["kernel", "build", str(yaml_path), "-o", str(out), "--headings", "1"]) == 2
    assert "headings" in capsys.readouterr().err
    assert main(["kernel", "export", str(tmp_path / "nope.kernel"), "-o", str(tmp_path / "x.npz")]) == 2
    assert "not found" in capsys.readouterr().err
