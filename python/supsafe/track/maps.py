"""Track maps: ROS map_server yaml + image (+ centerline csv) -> an occupancy grid with its centerline.

A map is the usual F1Tenth triple beside each other::

    NAME.yaml              image, resolution, origin [x, y, yaw], negate, occupied_thresh, free_thresh
    NAME.png (or .pgm)     the image the yaml names (relative to the yaml)
    NAME_centerline.csv    optional: x, y, w_right, w_left per line (driving order, loop not repeated);
                           x, y alone also works: the widths are then measured from the map

``--map`` may also be a folder holding the yaml (``D/D.yaml``, or the folder's only yaml). A map
without a csv uses the centerline extracted for it earlier (``--extract-centerline``), which is kept
in the cache folder (:func:`supsafe.cache.default_cache_dir`), keyed by the map's content, so a
read-only map folder works; see :mod:`supsafe.track.centerline_cache`.

Binarisation (which cells are drivable) follows one of two rules:

- ``binarize="yaml"`` (default): ROS map_server. The pixel's luminance v gives the occupancy
  probability p = (255 - v) / 255, or v / 255 when ``negate`` is set. In ``trinary`` (default) and
  ``scale`` mode a cell is occupied if p > occupied_thresh, free if p < free_thresh and unknown
  otherwise; in ``scale`` mode a pixel that is not fully opaque is unknown. In ``raw`` mode the pixel
  value is the occupancy in percent (0..100, anything above is unknown) and p = v / 100. Only free
  cells are drivable: unknown is *not*.
- ``binarize="gym"``: f1tenth_gym's rule, pixel > 128 is free (negate/thresholds ignored).

Images are flipped vertically so grid row j = 0 is the bottom image row, the row at the origin.
Every bad input raises :class:`~supsafe.errors.SupsafeError` naming the file and the problem. What
loads but is probably a mistake (a misspelt yaml key, thresholds that make SLAM grey drivable, tiny
isolated blobs in the free space) is a :class:`~supsafe.errors.SupsafeWarning`, one line each. With
``require_centerline`` (the caller will drive on it) the centerline is checked against the map first
(:func:`~supsafe.track.centerline_checks.validate_track`).

Noise speckles (:mod:`supsafe.track.despeckle`): ``despeckle=K`` (``--despeckle K``, or the yaml's own
``despeckle: K``, the one key supsafe reads beyond map_server's) makes every isolated blob of at most
K non-drivable cells in the free space drivable; every wall and larger obstacle stays as it was. Off
by default: such a blob may be a chair leg, and the supervisor knows only the map.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from .._core import Centerline, OccupancyGrid
from ..cache import default_cache_dir
from ..errors import SupsafeError, SupsafeWarning
from .centerline_checks import validate_track

__all__ = [
    "DEFAULT_MAP",
    "TrackMap",
    "KNOWN_YAML_KEYS",
    "SLAM_GREY",
    "SPECKLE_WARN_CELLS",
    "SUPSAFE_YAML_KEYS",
    "binarize_image",
    "centerline_cache_path",
    "load_centerline_csv",
    "load_map",
    "map_warnings",
    "unknown_cells",
    "missing_centerline_hint",
    "resolve_map",
    "shipped_maps",
]

PathLike = Union[str, "os.PathLike[str]"]

#: The map used when none is named: the generated ≈65 m lab loop (the paper's environment 1).
DEFAULT_MAP = "lab65"

_BINARIZE = ("yaml", "gym")
_MODES = ("trinary", "scale", "raw")
# ROS map_server's documented example values, used when a yaml leaves them out.
_DEFAULT_OCCUPIED_THRESH = 0.65
_DEFAULT_FREE_THRESH = 0.196
_GYM_FREE_ABOVE = 128  # f1tenth_gym: pixel > 128 is free
#: Keys map_server reads; anything else in a map yaml is probably a typo (``free_thres``).
KNOWN_YAML_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
#: Keys supsafe reads beyond map_server's: ``despeckle: K`` (see the module docstring).
SUPSAFE_YAML_KEYS = ("despeckle",)
#: Blobs of at most this many cells (2 x 2 px) in the free space are reported when not removed.
SPECKLE_WARN_CELLS = 4
SLAM_GREY = 205  #: map_saver's unknown
_CENTERLINE_CACHE_VERSION = 1  # bump when the extractor's output changes: old cached files are then not used


@dataclass(frozen=True)
class TrackMap:
    """A loaded track. ``image`` is the luminance image as stored (row 0 = top); ``grid`` holds the
    binarised, flipped occupancy (row 0 = bottom) and its distance field."""

    name: str
    yaml_path: Path
    image: np.ndarray
    grid: OccupancyGrid
    centerline: Centerline | None
    centerline_array: np.ndarray | None  #: [N, 4]: x, y, w_right, w_left [m]
    resolution: float
    origin: tuple
    warnings: tuple = ()  #: the load-time warnings (see :func:`map_warnings`), each already issued once
    centerline_path: Path | None = None  #: the csv the centerline came from (beside the map or cached)
    despeckle: int = 0  #: blobs of at most this many cells in the free space were made drivable
    speckles_removed: int = 0  #: ... and this many there were

    @property
    def free(self) -> np.ndarray:
        """Drivable cells as a bool (ny, nx) array, row 0 at the origin."""
        return self.grid.free_cells.astype(bool)

    @property
    def start_pose(self) -> tuple:
        """(x, y, yaw) of the centerline's first point, facing the driving direction."""
        points = self.centerline_array
        if self.centerline is None or points is None:  # loaded together: both or neither
            raise SupsafeError(
                f"{self.yaml_path}: map '{self.name}' has no centerline, so no start pose; "
                + missing_centerline_hint(self.yaml_path)
            )
        x, y = points[0, :2]
        return float(x), float(y), float(self.centerline.heading_at(0.0))


# ---------------------------------------------------------------------------------------------
# shipped maps


def _shipped_dirs() -> list:
    package = Path(__file__).resolve().parents[1]
    # Installed wheel: <site-packages>/supsafe/maps; source tree: <repo>/maps beside python/.
    dirs = [package / "maps"]
    repo = package.parents[1]
    if (repo / "pyproject.toml").is_file():
        dirs.append(repo / "maps")
    return dirs


def shipped_maps() -> dict:
    """Name -> yaml path of each map shipped with supsafe (``maps/<name>/<name>.yaml``)."""
    found: dict[str, Path] = {}
    for root in _shipped_dirs():
        if not root.is_dir():
            continue
        for sub in sorted(root.iterdir()):
            y = sub / f"{sub.name}.yaml"
            if sub.is_dir() and y.is_file():
                found.setdefault(sub.name, y)
    return found


def resolve_map(name_or_path: PathLike) -> Path:
    """The yaml of a shipped map by name, or a yaml path; a directory ``D`` means ``D/D.yaml``, else
    the one yaml in it (several: an error listing them)."""
    text = os.fspath(name_or_path)
    maps = shipped_maps()
    if text in maps:
        return maps[text]
    p = Path(text).expanduser()
    if p.is_dir():
        return _yaml_in_folder(p)
    if p.is_file():
        return p
    known = ", ".join(sorted(maps)) or "(none found)"
    if p.suffix.lower() in (".yaml", ".yml") or os.sep in text or "/" in text:
        raise SupsafeError(f"{text}: map file not found (shipped maps: {known})")
    raise SupsafeError(f"unknown map '{text}': not a shipped map (shipped maps: {known}) and not a path")


def _yaml_in_folder(folder: Path) -> Path:
    named = folder / f"{folder.name}.yaml"
    if named.is_file():
        return named
    found = sorted(f for f in folder.iterdir() if f.suffix.lower() in (".yaml", ".yml") and f.is_file())
    if len(found) == 1:
        return found[0]
    if not found:
        raise SupsafeError(f"{folder}: a folder with no map yaml in it (expected NAME.yaml beside its image)")
    raise SupsafeError(
        f"{folder}: {len(found)} yaml files in the folder ({', '.join(f.name for f in found)}): name the map's yaml"
    )


# ---------------------------------------------------------------------------------------------
# yaml


def _number(meta: dict, key: str, where: Path) -> float:
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise SupsafeError(f"{where}: {key} must be a number, got {v!r}")
    return float(v)


def _read_yaml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SupsafeError(f"{path}: map yaml not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SupsafeError(f"{path}: cannot read map yaml: {exc}") from None
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:  # one line: the problem and where, not PyYAML's multi-line report
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SupsafeError(f"{path}: malformed yaml{where}: {problem}") from None
    if not isinstance(meta, dict):
        raise SupsafeError(f"{path}: malformed map yaml: expected a mapping of keys, got {type(meta).__name__}")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise SupsafeError(f"{path}: map yaml is missing required key(s): {', '.join(missing)}")
    return meta


def _parse_meta(meta: dict, path: Path) -> dict:
    if not isinstance(meta["image"], str) or not meta["image"].strip():
        raise SupsafeError(f"{path}: 'image' must be a file name, got {meta['image']!r}")
    res = _number(meta, "resolution", path)
    if not math.isfinite(res) or res <= 0:
        raise SupsafeError(f"{path}: resolution must be finite and > 0, got {meta['resolution']!r}")
    origin = meta["origin"]
    if (
        not isinstance(origin, (list, tuple))
        or len(origin) != 3
        or any(isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) for v in origin)
    ):
        raise SupsafeError(f"{path}: origin must be 3 finite numbers [x, y, yaw], got {origin!r}")
    out: dict[str, Any] = {"image": meta["image"], "resolution": res, "origin": tuple(float(v) for v in origin)}
    for key, default in (("occupied_thresh", _DEFAULT_OCCUPIED_THRESH), ("free_thresh", _DEFAULT_FREE_THRESH)):
        v = _number(meta, key, path) if key in meta else default
        if not (0.0 <= v <= 1.0):
            raise SupsafeError(f"{path}: {key} must be in [0, 1], got {meta[key]!r}")
        out[key] = v
    if out["free_thresh"] > out["occupied_thresh"]:
        raise SupsafeError(
            f"{path}: free_thresh ({out['free_thresh']}) must not exceed occupied_thresh ({out['occupied_thresh']})"
        )
    negate = meta.get("negate", 0)
    if isinstance(negate, str) or negate not in (0, 1):  # bools and 0.0/1.0 are fine too
        raise SupsafeError(f"{path}: negate must be 0 or 1, got {negate!r}")
    out["negate"] = bool(negate)
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise SupsafeError(f"{path}: mode must be one of {', '.join(_MODES)}, got {mode!r}")
    out["mode"] = mode
    speckle = meta.get("despeckle")  # None: not said
    if speckle is not None and (isinstance(speckle, bool) or not isinstance(speckle, numbers.Integral) or speckle < 0):
        raise SupsafeError(f"{path}: despeckle must be a non-negative integer (cells), got {speckle!r}")
    out["despeckle"] = None if speckle is None else int(speckle)
    return out


# ---------------------------------------------------------------------------------------------
# image


def _read_image(path: Path, yaml_path: Path) -> tuple:
    """(luminance uint8 (h, w), alpha uint8 (h, w) or None) of the image as stored."""
    if not path.is_file():
        raise SupsafeError(f"{yaml_path}: map image {path} not found")
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("1", "L", "P", "RGB", "RGBA", "LA", "PA"):
                alpha = None
                if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in im.info):
                    alpha = np.asarray(im.convert("RGBA").getchannel("A"), dtype=np.uint8)
                lum = np.asarray(im.convert("L"), dtype=np.uint8)
            else:
                raise SupsafeError(
                    f"{yaml_path}: map image {path} has unsupported mode {mode} "
                    "(expected 8-bit grey, palette, RGB or RGBA)"
                )
    except SupsafeError:
        raise
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise SupsafeError(f"{yaml_path}: cannot read map image {path}: {exc}") from None
    if lum.ndim != 2 or lum.size == 0:
        raise SupsafeError(f"{yaml_path}: map image {path} is empty")
    return np.array(lum), alpha


def binarize_image(
    image: np.ndarray,
    *,
    rule: str = "yaml",
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = _DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = _DEFAULT_FREE_THRESH,
    alpha: np.ndarray | None = None,
) -> np.ndarray:
    """Drivable mask (bool, same orientation as ``image``) of a uint8 luminance image; see the module
    docstring for the rules."""
    v = np.asarray(image)
    if rule == "gym":
        return v > _GYM_FREE_ABOVE
    if rule != "yaml":
        raise SupsafeError(f"binarize must be one of {', '.join(_BINARIZE)}, got {rule!r}")
    if mode == "raw":
        p = v.astype(np.float64) / 100.0
        return (v <= 100) & (p < free_thresh)
    p = (v.astype(np.float64) / 255.0) if negate else ((255.0 - v) / 255.0)
    free = (p < free_thresh) & ~(p > occupied_thresh)
    if mode == "scale" and alpha is not None:
        free &= alpha == 255  # map_server: a not fully opaque pixel is unknown in scale mode
    return free


def unknown_cells(
    image: np.ndarray,
    free: np.ndarray,
    *,
    rule: str = "yaml",
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = _DEFAULT_OCCUPIED_THRESH,
    alpha: np.ndarray | None = None,
) -> np.ndarray:
    """Cells that are neither drivable (``free``, from :func:`binarize_image`) nor occupied: map_server's
    unknown (f1tenth_gym's rule has none)."""
    v = np.asarray(image)
    if rule == "gym":
        return np.zeros(v.shape, bool)
    if mode == "raw":
        occupied = (v <= 100) & (v.astype(np.float64) / 100.0 > occupied_thresh)
    else:
        p = (v.astype(np.float64) / 255.0) if negate else ((255.0 - v) / 255.0)
        occupied = p > occupied_thresh
        if mode == "scale" and alpha is not None:
            occupied &= alpha == 255
    return ~np.asarray(free, dtype=bool) & ~occupied


def map_warnings(meta: dict, image: np.ndarray, free: np.ndarray) -> list:
    """What in a map loads but is probably a mistake, one line each: yaml keys map_server does not read
    (a misspelt ``free_thres`` is silently ignored), and thresholds under which SLAM grey (205, unknown)
    is drivable when the image has grey pixels (the paper tracks' ``free_thresh: 0.2`` with trinary
    mode: p(205) = 50/255 = 0.196 < 0.2). ``meta`` is the yaml as read, ``free`` the drivable mask in
    the image's orientation."""
    out = []
    unknown_keys = sorted(str(k) for k in set(meta) - set(KNOWN_YAML_KEYS) - set(SUPSAFE_YAML_KEYS))
    if unknown_keys:
        out.append(f"unknown yaml key(s) {', '.join(unknown_keys)}: ignored (map_server reads "
                   f"{', '.join(KNOWN_YAML_KEYS)})")
    grey = np.asarray(image) == SLAM_GREY
    grey_free = int(np.count_nonzero(free & grey))
    if grey_free:
        negate = bool(meta.get("negate", 0))
        p_grey = SLAM_GREY / 255.0 if negate else (255.0 - SLAM_GREY) / 255.0
        free_thresh = meta.get("free_thresh", _DEFAULT_FREE_THRESH)
        out.append(
            f"{grey_free} grey ({SLAM_GREY}, SLAM unknown) pixels count as free: occupancy {p_grey:.3f} is below "
            f"free_thresh {free_thresh}{' with negate' if negate else ''}; use free_thresh "
            f"{math.floor(p_grey * 1000) / 1000:g} or lower to keep unknown space undrivable"
        )
    return out


# ---------------------------------------------------------------------------------------------
# centerline csv


def load_centerline_csv(path: PathLike, grid: OccupancyGrid | None = None) -> np.ndarray:
    """[N, 4] array (x, y, w_right, w_left) from a csv; ``#`` comments and one header line allowed.
    A last point repeating the first (an explicitly closed loop) is dropped. A csv of x, y alone gets
    its widths measured from ``grid`` (:func:`~supsafe.track.centerline_extraction.centerline_widths`);
    without a grid it is an error."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise SupsafeError(f"{path}: centerline csv not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SupsafeError(f"{path}: cannot read centerline csv: {exc}") from None
    rows: list[list[float]] = []
    seen_data = False
    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.replace(";", ",").split(",")]
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if not seen_data and not rows and all(f and not _is_number(f) for f in fields):
                seen_data = True  # a header line such as "x_m, y_m, w_tr_right_m, w_tr_left_m"
                continue
            raise SupsafeError(f"{path}:{lineno}: malformed centerline row {raw.strip()!r}: not numbers") from None
        seen_data = True
        columns = len(rows[0]) if rows else len(values)
        if len(values) != columns or columns not in (2, 4):
            raise SupsafeError(
                f"{path}:{lineno}: malformed centerline row: expected 4 columns (x, y, w_right, w_left) or 2 (x, y) "
                f"in every row, got {len(values)}" + (f" after {columns}" if len(values) != columns else "")
            )
        if not all(math.isfinite(x) for x in values):
            raise SupsafeError(f"{path}:{lineno}: malformed centerline row: non-finite value in {raw.strip()!r}")
        if columns == 4 and (values[2] < 0 or values[3] < 0):
            raise SupsafeError(f"{path}:{lineno}: malformed centerline row: negative half-width")
        rows.append(values)
    if len(rows) >= 2 and rows[-1][:2] == rows[0][:2]:
        rows.pop()
    if len(rows) < 3:
        raise SupsafeError(f"{path}: malformed centerline csv: needs at least 3 points, found {len(rows)}")
    arr = np.array(rows, dtype=np.float64)
    if arr.shape[1] == 4:
        return arr
    if grid is None:
        raise SupsafeError(f"{path}: a centerline of x, y alone: its widths are measured from the map (load it with "
                           "load_map, or add w_right, w_left columns)")
    # scipy and scikit-image take about a second to import: only a csv without widths needs them. Absolute:
    # the old module path supsafe.maps aliases this module, and a relative import would then warn.
    from supsafe.track.centerline_extraction import centerline_widths

    return np.column_stack([arr, centerline_widths(grid, arr)])


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _centerline_from_array(arr: np.ndarray, path: Path) -> Centerline:
    try:
        return Centerline(arr[:, :2], arr[:, 2:4])
    except ValueError as exc:  # e.g. repeated consecutive points
        raise SupsafeError(f"{path}: malformed centerline: {str(exc).removeprefix('supsafe: ')}") from None


def missing_centerline_hint(yaml_path: PathLike) -> str:
    """How to make a map's missing centerline, for every "has no centerline" message."""
    return (f"make one with: supsafe map centerline {yaml_path} (writes it beside the map), or pass "
            "--extract-centerline (keeps it in the cache)")


def centerline_cache_path(grid: OccupancyGrid) -> Path:
    """Where the centerline extracted for a map is cached: beside the kernels, named by a digest of the
    map's content (occupancy hash, size, resolution, origin), not of its name or folder, so a read-only
    map folder, a copy or a renamed map finds it."""
    key = {
        "map_hash": int(grid.hash),
        "shape": list(grid.shape),
        "resolution": float(grid.resolution),
        "origin": [float(v) for v in grid.origin],
        "extractor": _CENTERLINE_CACHE_VERSION,
    }
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return default_cache_dir() / f"centerline-{digest}.csv"


# ---------------------------------------------------------------------------------------------
# the loader


def load_map(
    yaml_path: PathLike,
    *,
    binarize: str = "yaml",
    centerline: PathLike | None = None,
    require_centerline: bool = False,
    despeckle: int | None = None,
) -> TrackMap:
    """Load a map_server yaml + image (+ centerline csv) as a :class:`TrackMap`.

    ``yaml_path`` may also name a shipped map (see :func:`resolve_map`). ``centerline`` is a csv
    path; by default ``<yaml stem>_centerline.csv`` beside the yaml is used when it exists, else the
    one extracted for this map earlier (:func:`centerline_cache_path`); a path given explicitly must
    exist. With ``require_centerline`` a missing centerline is an error, and the centerline must suit
    the map (:func:`~supsafe.track.centerline_checks.validate_track`: the same frame, a closed loop).
    Each of :func:`map_warnings` is issued as a :class:`~supsafe.errors.SupsafeWarning`.
    An all-occupied map loads: an empty track is reported by whoever needs free space.
    ``despeckle`` (cells; None: the yaml's ``despeckle``, else 0) makes the isolated blobs of at most
    that many cells in the free space drivable (:func:`~supsafe.track.despeckle.despeckle`); when
    neither says and the map has blobs of up to :data:`SPECKLE_WARN_CELLS` cells, a warning says so
    (an explicit 0 keeps them as obstacles without it).
    """
    if binarize not in _BINARIZE:
        raise SupsafeError(f"binarize must be one of {', '.join(_BINARIZE)}, got {binarize!r}")
    given = Path(os.fspath(yaml_path)).expanduser()
    path = given if given.suffix.lower() in (".yaml", ".yml") and not given.is_dir() else resolve_map(yaml_path)
    raw_meta = _read_yaml(path)
    meta = _parse_meta(raw_meta, path)
    image_path = (path.parent / meta["image"]).resolve()
    image, alpha = _read_image(image_path, path)
    free = binarize_image(
        image,
        rule=binarize,
        mode=meta["mode"],
        negate=meta["negate"],
        occupied_thresh=meta["occupied_thresh"],
        free_thresh=meta["free_thresh"],
        alpha=alpha,
    )
    found = map_warnings(raw_meta, image, free)
    # scipy.ndimage (a quarter of a second to import) labels the blobs: imported by the loader, not by
    # `import supsafe`. Absolute, as for centerline_widths below.
    from supsafe.track.despeckle import despeckle as remove_speckles
    from supsafe.track.despeckle import speckle_warning

    said = meta["despeckle"] if despeckle is None else despeckle
    if isinstance(said, bool) or (said is not None and (not isinstance(said, numbers.Integral) or said < 0)):
        raise SupsafeError(f"despeckle must be a non-negative number of cells, got {said!r}")
    speckle = 0 if said is None else int(said)
    unknown = unknown_cells(image, free, rule=binarize, mode=meta["mode"], negate=meta["negate"],
                            occupied_thresh=meta["occupied_thresh"], alpha=alpha)
    removed = 0
    if speckle > 0:
        free, removed = remove_speckles(free, speckle, unknown=unknown)
    elif said is None:
        line = speckle_warning(free, SPECKLE_WARN_CELLS, unknown)
        if line is not None:
            found.append(line)
    # Grid row j = 0 is the bottom image row (the one at the origin).
    grid = OccupancyGrid(np.ascontiguousarray(free[::-1]), meta["resolution"], meta["origin"])
    for line in found:
        warnings.warn(f"{path}: {line}", SupsafeWarning, stacklevel=2)

    if centerline is not None:
        cl_path = Path(centerline)
        if not cl_path.is_file():
            raise SupsafeError(f"{cl_path}: centerline csv not found")
    else:
        cl_path = path.with_name(f"{path.stem}_centerline.csv")
        if not cl_path.is_file() and centerline_cache_path(grid).is_file():
            cl_path = centerline_cache_path(grid)
    cl_array = cl = None
    if cl_path.is_file():
        cl_array = load_centerline_csv(cl_path, grid)
        cl = _centerline_from_array(cl_array, cl_path)
    elif require_centerline:
        raise SupsafeError(
            f"{path}: map '{path.stem}' has no centerline: expected {path.with_name(f'{path.stem}_centerline.csv')} "
            "(x, y, w_right, w_left per line); " + missing_centerline_hint(path)
        )
    track_map = TrackMap(
        name=path.stem,
        yaml_path=path,
        image=image,
        grid=grid,
        centerline=cl,
        centerline_array=cl_array,
        resolution=meta["resolution"],
        origin=meta["origin"],
        warnings=tuple(found),
        centerline_path=cl_path if cl is not None else None,
        despeckle=speckle,
        speckles_removed=removed,
    )
    if require_centerline:
        validate_track(track_map)
    return track_map
