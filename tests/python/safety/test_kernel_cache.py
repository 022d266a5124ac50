"""The on-disk kernel cache and the one kernel loader behind make_supervisor."""

from __future__ import annotations

import pytest

from supsafe.errors import SupsafeError
from supsafe.safety.kernel import kernel_params
from supsafe.safety.kernel_cache import get_kernel, kernel_cache_path
from supsafe.safety.supervisor import make_supervisor
from supsafe.track.maps import load_map


def test_a_cached_kernel_is_reused_and_a_damaged_one_rebuilt(tmp_path):
    track = load_map("lab17")
    params = kernel_params("paper")
    kernel, info = get_kernel(track, params, cache_dir=tmp_path)
    assert not info["cached"] and info["path"] == kernel_cache_path(track, params, tmp_path)
    again, info = get_kernel(track, params, cache_dir=tmp_path)
    assert info["cached"] and (again.safe == kernel.safe).all()
    info["path"].write_bytes(b"damaged")
    rebuilt, info = get_kernel(track, params, cache_dir=tmp_path)
    assert not info["cached"] and (rebuilt.safe == kernel.safe).all()


def test_make_supervisor_loads_a_kernel_file_through_the_one_loader(tmp_path):
    track = load_map("lab17")
    kernel, info = get_kernel(track, kernel_params("paper"), cache_dir=tmp_path)
    assert make_supervisor(track, info["path"]) is not None
    with pytest.raises(SupsafeError, match="missing.kernel: kernel file not found"):
        make_supervisor(track, tmp_path / "missing.kernel")
    (tmp_path / "junk.kernel").write_bytes(b"hello, not a kernel")
    with pytest.raises(SupsafeError, match="junk.kernel.*not a supsafe kernel file"):
        make_supervisor(track, tmp_path / "junk.kernel")
