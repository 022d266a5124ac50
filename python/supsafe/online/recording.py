"""Files of an online run: recordings of the scans and poses a trainer saw (:func:`save_recording`,
replayed by the example drivers), plain column CSVs, and the bundle a C++ driver loads
(:func:`export_driver_bundle`)."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from ..errors import SupsafeError
from ..safety.kernel import PROFILES, kernel_params
from ..track.maps import load_map

__all__ = ["RECORDING_COLUMNS", "save_recording", "load_recording", "write_columns", "write_text_atomically",
           "export_driver_bundle", "kernel_profile_of", "bundle_kernel_profile"]

#: Columns of a recording (:func:`save_recording`), then ``obs_0 .. obs_{n-1}``.
RECORDING_COLUMNS = ("tick", "time", "x", "y", "steer", "speed", "yaw", "yaw_rate", "slip", "pending_steer",
                     "agent_steer", "applied_steer", "applied_speed", "intervened")



@contextlib.contextmanager
def _atomic_text(path: Path) -> Iterator:
    """A text file beside ``path`` that replaces it only once written whole: a run killed while it
    writes keeps the previous file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            yield fh
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomically(path, text: str) -> Path:
    """``text`` as the file ``path``, which a run killed while it writes leaves as it was."""
    path = Path(path)
    with _atomic_text(path) as fh:
        fh.write(text)
    return path


def write_columns(path, cols: dict) -> Path:
    """Equal-length columns (name -> array) as a CSV with a header line."""
    path = Path(path)
    names = list(cols)
    n = len(cols[names[0]]) if names else 0
    with _atomic_text(path) as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([cols[c][i].item() if hasattr(cols[c][i], "item") else cols[c][i] for c in names])
    return path


def save_recording(path, step_log: dict) -> Path:
    """Write a trainer's :meth:`~supsafe.online.trainer.OnlineTrainer.step_log` as CSV (header
    :data:`RECORDING_COLUMNS` then ``obs_k``): the recorded scans and poses the C++ example driver
    (``examples/cpp/kernel_driver.cpp``) and its Python twin replay."""
    path = Path(path)
    obs = np.asarray(step_log["obs"])
    n = len(step_log["tick"])
    header = list(RECORDING_COLUMNS) + [f"obs_{k}" for k in range(obs.shape[1] if obs.ndim == 2 else 0)]
    with _atomic_text(path) as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(n):
            row = [int(step_log["tick"][i])] + [repr(float(step_log[c][i])) for c in RECORDING_COLUMNS[1:-1]]
            row.append(int(step_log["intervened"][i]))
            row += [f"{float(v):.7g}" for v in obs[i]]  # float32 values: 7 digits keep them
            w.writerow(row)
    return path


def load_recording(path) -> dict:
    """What :func:`save_recording` wrote: the columns as arrays and ``obs`` [n, beams]."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SupsafeError(f"{path}: cannot read the recording ({exc})") from None
    if not rows or tuple(rows[0][: len(RECORDING_COLUMNS)]) != RECORDING_COLUMNS:
        raise SupsafeError(f"{path}: not a supsafe recording (expected the header {','.join(RECORDING_COLUMNS)},...)")
    header = rows[0]
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64).reshape(-1, len(header))
    except ValueError as exc:
        raise SupsafeError(f"{path}: malformed recording ({exc})") from None
    out = {c: data[:, k] for k, c in enumerate(RECORDING_COLUMNS)}
    out["tick"] = out["tick"].astype(np.int64)
    out["intervened"] = out["intervened"].astype(np.int64)
    out["obs"] = data[:, len(RECORDING_COLUMNS):].astype(np.float32)
    return out


def kernel_profile_of(params) -> str:
    """The profile (``paper``, ``robust``) whose parameters ``params`` are, else ``custom``."""
    return next((p for p in PROFILES if params == kernel_params(p)), "custom")


def bundle_kernel_profile(map_yaml) -> str | None:
    """The kernel profile a driver bundle's recording was made with (``kernel_profile`` in the
    ``<name>.grid.json`` beside ``map_yaml``); None when the bundle does not say (older bundles)."""
    path = Path(map_yaml).with_suffix(".grid.json")
    if not path.is_file():
        return None
    try:
        facts = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SupsafeError(f"{path}: unreadable bundle facts ({exc})") from None
    profile = facts.get("kernel_profile") if isinstance(facts, dict) else None
    return profile if isinstance(profile, str) else None


def export_driver_bundle(track_map, out_dir, *, kernel=None, step_log: dict | None = None,
                         kernel_profile: str | None = None) -> dict:
    """Write what a C++ driver (``examples/cpp/kernel_driver.cpp``, ``supsafe/map_io.hpp``) loads:
    ``<name>.pgm`` (the map image as stored, 8-bit P5) with ``<name>.yaml`` naming it (the other keys
    as in the map's own yaml), ``<name>_centerline.csv``, ``<name>.grid.json`` (the grid's size,
    free-cell count and hash, for checking a C++ loader, and ``kernel_profile``: the profile of the
    kernel that supervised the recording, ``kernel_profile`` or else ``kernel``'s, so that a driver's
    ``--check`` refuses a kernel of another profile), and optionally ``<name>.kernel``
    (``kernel.save``) and ``recording.csv`` (:func:`save_recording` of ``step_log``). Returns the
    paths. Raises when the PGM would not load as the same grid (e.g. a map that needs its alpha
    channel)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = track_map.name
    paths = {"pgm": out / f"{name}.pgm", "yaml": out / f"{name}.yaml", "centerline": out / f"{name}_centerline.csv",
             "grid": out / f"{name}.grid.json"}
    Image.fromarray(np.asarray(track_map.image, dtype=np.uint8), mode="L").save(paths["pgm"])
    meta = yaml.safe_load(Path(track_map.yaml_path).read_text(encoding="utf-8"))
    meta["image"] = paths["pgm"].name
    paths["yaml"].write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None), encoding="utf-8")
    src = Path(track_map.yaml_path).with_name(f"{Path(track_map.yaml_path).stem}_centerline.csv")
    if not src.is_file():
        raise SupsafeError(f"{track_map.yaml_path}: no centerline csv to export")
    shutil.copyfile(src, paths["centerline"])
    again = load_map(paths["yaml"])
    if again.grid.hash != track_map.grid.hash:
        raise SupsafeError(f"{paths['yaml']}: the PGM export does not load as the same grid (hash differs)")
    g = track_map.grid
    facts = {
        "nx": int(g.nx), "ny": int(g.ny), "resolution": float(g.resolution), "origin": list(g.origin),
        "free_cells": int(np.count_nonzero(g.free_cells)), "hash": f"{int(g.hash):016x}",
    }
    if kernel_profile is None and kernel is not None:
        kernel_profile = kernel_profile_of(kernel.params)
    if kernel_profile is not None:
        facts["kernel_profile"] = kernel_profile
    paths["grid"].write_text(json.dumps(facts, indent=2) + "\n", encoding="utf-8")
    if kernel is not None:
        paths["kernel"] = out / f"{name}.kernel"
        kernel.save(str(paths["kernel"]))
    if step_log is not None:
        paths["recording"] = save_recording(out / "recording.csv", step_log)
    return paths
