"""The successor-table cache from Python (cpp/src/table_cache.cpp; its C++ tests are test_table_cache.cpp):
where the façade puts it, that the kernel cache keeps speed kernels' tables beside the kernels, and that a
kernel loaded with a cached table is the kernel that was saved."""

from __future__ import annotations

import numpy as np
from reference_kernel import kernel_array
from test_speed_kernel import COARSE as SPEED_COARSE
from test_speed_kernel import _open_square

from supsafe.safety.kernel import build_kernel, kernel_params, load_kernel, read_kernel, table_cache_dir
from supsafe.safety.kernel_cache import get_kernel
from supsafe.track.maps import load_map

# The speed-kernel tests' open square, with a coarser speed grid still (2 levels to 1 m/s, 2 samples per bin).
COARSE = dict(SPEED_COARSE, speeds=2, speed=1.0, speed_samples=2)


def test_where_the_facade_keeps_tables(monkeypatch, tmp_path):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    assert table_cache_dir() == str(tmp_path / "cache" / "tables")
    assert table_cache_dir(True) == str(tmp_path / "cache" / "tables")
    assert table_cache_dir(None) == "" and table_cache_dir(False) == ""
    assert table_cache_dir(tmp_path / "mine") == str(tmp_path / "mine")


def test_speed_kernel_table_is_cached_and_the_loaded_kernel_unchanged(tmp_path):
    grid, tables = _open_square(), tmp_path / "tables"
    params = kernel_params("robust", live=0, **COARSE)
    built = build_kernel(grid, params=params, threads=2, table_cache=tables)
    assert len(list(tables.glob("table-*.bin"))) == 1
    path = tmp_path / "k.kernel"
    built.save(str(path))
    for loaded in (load_kernel(path, grid, params=params, table_cache=tables), read_kernel(path, table_cache=tables)):
        assert loaded.params == params
        assert np.array_equal(kernel_array(loaded), kernel_array(built))
    # The constant-speed kernel's table is not cached (it generates in well under a second).
    build_kernel(grid, params=kernel_params("robust", cells_per_metre=10, headings=16), table_cache=tables)
    assert len(list(tables.glob("table-*.bin"))) == 1


def test_kernel_cache_keeps_tables_beside_the_kernels(tmp_path):
    track = load_map("lab17")
    params = kernel_params("robust", live=0, **COARSE)
    kernel, info = get_kernel(track, params, cache_dir=tmp_path, say=None)
    assert not info["cached"] and len(list((tmp_path / "tables").glob("table-*.bin"))) == 1
    again, info = get_kernel(track, params, cache_dir=tmp_path, say=None)
    assert info["cached"] and np.array_equal(kernel_array(again), kernel_array(kernel))
    # use_cache=False writes nothing.
    get_kernel(track, params, cache_dir=tmp_path / "off", use_cache=False, say=None)
    assert not (tmp_path / "off").exists()
