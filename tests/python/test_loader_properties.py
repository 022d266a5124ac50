"""Property tests for the Python-side loaders of files a user hands over (issue 14, item 2): a map
yaml + image, a recording, a run directory and its checkpoints. Whatever the bytes, each loader
either returns or raises SupsafeError with a one-line message; no other exception type escapes."""

from __future__ import annotations

import io
import json
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from supsafe.errors import SupsafeError, SupsafeWarning
from supsafe.online.recording import RECORDING_COLUMNS, load_recording
from supsafe.rl.checkpoint import load_checkpoint
from supsafe.rl.run_dir import load_run_config
from supsafe.rl.td3 import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, TD3
from supsafe.track.maps import load_map

# Hypothesis reports a failing example through hypothesis.extra._patching, whose import (libcst ->
# mypy_extensions.TypedDict) warns outside any test, where the suite's filterwarnings=error turns
# the report into an INTERNALERROR. Importing it here, with that one warning ignored, keeps the report.
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", "mypy_extensions.TypedDict is deprecated", DeprecationWarning)
    try:
        import hypothesis.extra._patching  # noqa: F401
    except ImportError:  # libcst missing: hypothesis skips the patch, nothing warns
        pass

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

GOOD_YAML = (
    "image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def _loads_or_refuses(load, *args, **kwargs):
    """Run ``load``; a SupsafeError must be one line (a SupsafeWarning is allowed). Returns the result or None."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SupsafeWarning)
            return load(*args, **kwargs)
    except SupsafeError as exc:
        message = str(exc)
        assert message and "\n" not in message, repr(message)
        return None


def _scratch() -> Path:
    return Path(tempfile.mkdtemp(prefix="supsafe-prop-"))


def _mutate(data: bytes, edits: list) -> bytes:
    """``data`` with (position, byte) overwrites, cuts and insertions applied."""
    buf = bytearray(data)
    for kind, pos, value in edits:
        if not buf:
            break
        pos %= len(buf)
        if kind == 0:
            buf[pos] = value
        elif kind == 1:
            del buf[pos:]
        else:
            buf.insert(pos, value)
    return bytes(buf)


edits_strategy = st.lists(st.tuples(st.integers(0, 2), st.integers(0, 10_000), st.integers(0, 255)), max_size=6)


def _image_bytes(kind: str, pixels: np.ndarray) -> bytes:
    h, w = pixels.shape
    if kind == "P2":
        body = "\n".join(" ".join(str(int(v)) for v in row) for row in pixels)
        return f"P2\n{w} {h}\n255\n{body}\n".encode()
    if kind == "P5":
        return f"P5\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes()
    out = io.BytesIO()
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(out, format="PNG")
    return out.getvalue()


pixels_strategy = st.tuples(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**32 - 1)).map(
    lambda t: np.random.default_rng(t[2]).choice(np.array([0, 205, 254], dtype=np.uint8), size=(t[0], t[1]))
)


# ---------------------------------------------------------------------------------------------
# map yaml + image


@SETTINGS
@given(kind=st.sampled_from(["P2", "P5", "PNG"]), pixels=pixels_strategy, edits=edits_strategy)
def test_map_image_loads_or_refuses(kind, pixels, edits):
    folder = _scratch()
    try:
        (folder / "m.yaml").write_text(GOOD_YAML, encoding="utf-8")
        (folder / "m.pgm").write_bytes(_mutate(_image_bytes(kind, pixels), edits))
        _loads_or_refuses(load_map, folder / "m.yaml")
    finally:
        shutil.rmtree(folder)


yaml_values = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(-5, 5), max_size=4),
)


@SETTINGS
@given(
    changes=st.dictionaries(
        st.sampled_from(["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode",
                         "despeckle", "extra"]),
        yaml_values, max_size=4,
    ),
    drop=st.sets(st.sampled_from(["image", "resolution", "origin", "occupied_thresh"]), max_size=2),
)
def test_map_yaml_values_load_or_refuse(changes, drop):
    folder = _scratch()
    try:
        meta = yaml.safe_load(GOOD_YAML)
        meta.update(changes)
        for key in drop:
            meta.pop(key, None)
        (folder / "m.yaml").write_text(yaml.safe_dump(meta), encoding="utf-8")
        (folder / "m.pgm").write_bytes(_image_bytes("P5", np.full((6, 6), 254, dtype=np.uint8)))
        _loads_or_refuses(load_map, folder / "m.yaml")
    finally:
        shutil.rmtree(folder)


@SETTINGS
@given(edits=edits_strategy, text=st.one_of(st.none(), st.text(max_size=80)))
def test_map_yaml_text_loads_or_refuses(edits, text):
    folder = _scratch()
    try:
        data = GOOD_YAML.encode() if text is None else text.encode("utf-8", "surrogatepass")
        (folder / "m.yaml").write_bytes(_mutate(data, edits))
        (folder / "m.pgm").write_bytes(_image_bytes("P5", np.full((6, 6), 254, dtype=np.uint8)))
        _loads_or_refuses(load_map, folder / "m.yaml")
    finally:
        shutil.rmtree(folder)


# ---------------------------------------------------------------------------------------------
# recordings


def _recording_text(rows: int) -> str:
    header = list(RECORDING_COLUMNS) + ["obs_0", "obs_1"]
    lines = [",".join(header)]
    for i in range(rows):
        lines.append(",".join([str(i)] + ["0.5"] * (len(header) - 1)))
    return "\n".join(lines) + "\n"


@SETTINGS
@given(rows=st.integers(0, 4), edits=edits_strategy, garbage=st.one_of(st.none(), st.binary(max_size=64)))
def test_recording_loads_or_refuses(rows, edits, garbage):
    folder = _scratch()
    try:
        data = _recording_text(rows).encode() if garbage is None else garbage
        (folder / "recording.csv").write_bytes(_mutate(data, edits))
        _loads_or_refuses(load_recording, folder / "recording.csv")
    finally:
        shutil.rmtree(folder)


def test_recording_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "recording.csv"
    path.write_bytes(b"tick,\xff\xfe\n")
    with pytest.raises(SupsafeError, match="cannot read the recording"):
        load_recording(path)


# ---------------------------------------------------------------------------------------------
# run directories and checkpoints


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-3, 10**6), st.floats(allow_nan=False), st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=6,
)


@SETTINGS
@given(
    config=st.one_of(
        json_values,
        st.dictionaries(st.sampled_from(["seed", "total_steps", "map", "td3", "log_format", "despeckle"]),
                        json_values, max_size=3),
    ),
    edits=edits_strategy,
)
def test_run_config_loads_or_refuses(config, edits):
    folder = _scratch()
    try:
        (folder / "config.json").write_bytes(_mutate(json.dumps(config).encode(), edits))
        _loads_or_refuses(load_run_config, folder)
    finally:
        shutil.rmtree(folder)


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "agent.pt"
    TD3(4, 2).save(path)
    return path


@SETTINGS
@given(edits=edits_strategy)
def test_checkpoint_loads_or_refuses(checkpoint_path, edits):
    folder = _scratch()
    try:
        (folder / "agent.pt").write_bytes(_mutate(checkpoint_path.read_bytes(), edits))
        _loads_or_refuses(load_checkpoint, folder / "agent.pt")
        _loads_or_refuses(TD3.load, folder / "agent.pt")
    finally:
        shutil.rmtree(folder)


@SETTINGS
@given(payload=st.dictionaries(st.sampled_from(["format", "version", "agent", "buffer", "extra"]), json_values,
                               max_size=5))
def test_foreign_checkpoint_payload_is_refused(payload):
    folder = _scratch()
    try:
        payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **payload}
        torch.save(payload, folder / "agent.pt")
        _loads_or_refuses(load_checkpoint, folder / "agent.pt")
    finally:
        shutil.rmtree(folder)


# ---------------------------------------------------------------------------------------------
# regressions: what the properties found


def test_checkpoint_without_agent_state_is_refused(tmp_path):
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION}, tmp_path / "agent.pt")  # was KeyError
    with pytest.raises(SupsafeError, match="agent state"):
        load_checkpoint(tmp_path / "agent.pt")
    with pytest.raises(SupsafeError, match="agent state"):
        TD3.load(tmp_path / "agent.pt")


def test_checkpoint_with_mistyped_agent_state_is_refused(tmp_path):
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "agent": {"config": 1}}, tmp_path / "a.pt")
    with pytest.raises(SupsafeError, match="damaged agent state"):
        TD3.load(tmp_path / "a.pt")


def test_checkpoint_with_damaged_loop_state_is_refused(checkpoint_path, tmp_path):
    payload = torch.load(checkpoint_path, weights_only=True)
    torch.save({**payload, "buffer": {"format": "nope"}}, tmp_path / "a.pt")
    with pytest.raises(SupsafeError, match="replay"):
        load_checkpoint(tmp_path / "a.pt")


def test_damaged_checkpoint_error_is_one_line(checkpoint_path, tmp_path):
    (tmp_path / "a.pt").write_bytes(b"\0" + checkpoint_path.read_bytes()[1:])  # torch's report had 5 lines
    with pytest.raises(SupsafeError) as info:
        load_checkpoint(tmp_path / "a.pt")
    assert "\n" not in str(info.value)
