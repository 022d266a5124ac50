"""The kernel files a study's runs read, without Ray: which files prepare_kernels names (a robust kernel's choice
record too) and the real study's car kernel, where a worker looks for them, writing them into a worker's cache folder
(once; a wrong size refused), and a worker that got them building nothing."""

from pathlib import Path

import pytest

from supsafe.errors import SupsafeError
from supsafe.execution import make_backend
from supsafe.execution.kernel_files import KernelFile, cached_kernel_files, materialise, missing_files, worker_path
from supsafe.execution.train_task import prepare_kernels
from supsafe.online.car import car_supervisor, car_vehicle_params
from supsafe.rl.train_config import TrainConfig
from supsafe.safety.kernel import kernel_params
from supsafe.safety.kernel_cache import get_kernel
from supsafe.track.maps import load_map


def test_prepare_kernels_names_each_kernel_file_once(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    config = TrainConfig(map="lab17", method="supervisor", kernel_profile="paper").to_dict()
    lines = []
    files = prepare_kernels([{"map": "lab17", "config": config}] * 3, lines.append)
    assert len(files) == 1 and sum("built in" in line for line in lines) == 1
    (file,) = files
    assert file.path == str(tmp_path / "cache" / file.name) and file.cache_dir is None
    assert file.size == (tmp_path / "cache" / file.name).stat().st_size > 0
    assert missing_files(files) == []
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "worker"))  # a node with its own cache folder
    assert worker_path(file) == tmp_path / "worker" / file.name and missing_files(files) == [file.name]


def test_a_file_is_written_into_the_worker_cache_once(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "worker"))
    file = KernelFile("paper-0123.kernel", "/elsewhere/paper-0123.kernel", 5)
    assert materialise(file, b"12345") is True
    assert (tmp_path / "worker" / "paper-0123.kernel").read_bytes() == b"12345"
    assert materialise(file, b"12345") is False and missing_files([file]) == []
    other = KernelFile("paper-4567.kernel", "/elsewhere/paper-4567.kernel", 5, cache_dir=str(tmp_path / "own"))
    with pytest.raises(SupsafeError, match="4 bytes received, 5 expected"):
        materialise(other, b"1234")
    assert materialise(other, b"abcde") and (tmp_path / "own" / "paper-4567.kernel").is_file()
    assert [p.name for p in (tmp_path / "worker").iterdir()] == ["paper-0123.kernel"]  # no temporary left


def test_the_kernel_transfer_is_for_ray_only():
    with pytest.raises(SupsafeError, match="--kernel-transfer is for --backend ray"):
        make_backend("local", kernel_transfer="object-store")
    with pytest.raises(SupsafeError, match="unknown kernel transfer 'nfs'"):
        make_backend("ray", kernel_transfer="nfs")


def test_the_real_study_names_the_car_kernel_the_car_supervisor_built(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    track = load_map("lab17", require_centerline=True)
    params = kernel_params("paper", vehicle=car_vehicle_params())  # as studies.real.run_real_study names it
    assert cached_kernel_files(track, params) == []
    car_supervisor(track, profile="paper")
    (file,) = cached_kernel_files(track, params)
    assert (tmp_path / "cache" / file.name).stat().st_size == file.size


@pytest.mark.slow
def test_the_files_sent_for_a_robust_kernel_spare_a_worker_any_build(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "driver"))
    config = TrainConfig(map="lab17", method="supervisor", kernel_profile="robust").to_dict()
    files = prepare_kernels([{"map": "lab17", "config": config}], lambda line: None)
    assert sorted(f.name.split("-")[0] for f in files) == ["choice", "robust"]  # the kernel and the per-map choice
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "worker"))  # a node with its own, empty cache
    assert all(materialise(f, Path(f.path).read_bytes()) for f in files)
    said = []
    _, info = get_kernel(load_map("lab17", require_centerline=True), profile="robust", say=said.append)
    assert info["cached"] and not any("building" in line for line in said)
    assert info["path"] == tmp_path / "worker" / next(f.name for f in files if f.name.endswith(".kernel"))
