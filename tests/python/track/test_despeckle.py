"""track.despeckle and load_map's despeckle: which blobs are noise, that nothing else changes, the
warning when they are kept, and the option reaching load_map from the command line."""

import numpy as np
import pytest
from PIL import Image

from supsafe._core import OccupancyGrid
from supsafe.cli.main import main
from supsafe.errors import SupsafeError, SupsafeWarning
from supsafe.safety.kernel import kernel_params
from supsafe.safety.kernel_cache import kernel_cache_path
from supsafe.track.despeckle import despeckle, isolated_blobs
from supsafe.track.maps import load_map


def room(shape=(30, 40)):
    """A free room with a one-cell wall all around (row/column 0 and -1)."""
    free = np.ones(shape, bool)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    return free


def test_isolated_one_and_two_cell_blobs_are_removed():
    free = room()
    free[5, 5] = False  # 1 cell
    free[10, 10:12] = False  # 2 cells side by side
    free[15, 15] = free[16, 16] = False  # 2 cells touching diagonally: one 8-connected blob
    cleaned, removed = despeckle(free, 2)
    assert removed == 3
    np.testing.assert_array_equal(cleaned, room())


def test_a_three_cell_blob_is_kept():
    free = room()
    free[8, 8:11] = False
    cleaned, removed = despeckle(free, 2)
    assert removed == 0 and np.array_equal(cleaned, free)
    assert despeckle(free, 3)[1] == 1


def test_a_blob_touching_a_wall_is_kept_and_walls_and_boxes_are_unchanged_bit_for_bit():
    free = room()
    free[1, 20] = False  # attached to the bottom wall (its 4-neighbour)
    free[1, 30] = False
    free[2, 31] = False  # a 2-cell spur attached diagonally
    free[10:16, 10:16] = False  # a box
    free[11:15, 11:15] = True  # ... hollow
    free[20, 25] = False  # the one speckle
    cleaned, removed = despeckle(free, 2)
    assert removed == 1
    expected = free.copy()
    expected[20, 25] = True
    np.testing.assert_array_equal(cleaned, expected)


def test_blobs_on_the_border_or_next_to_unknown_are_kept():
    free = np.ones((20, 20), bool)  # no wall: the free space reaches the image edge
    free[0, 5] = False  # on the border: beyond it nothing is known
    free[19, 19] = False  # in the corner
    free[10, 10] = False  # an isolated one
    free[5, 14:16] = False  # an occupied cell next to an unknown one (unknown is not drivable either)
    unknown = np.zeros_like(free)
    unknown[5, 15] = True
    cleaned, removed = despeckle(free, 2, unknown=unknown)
    assert removed == 1 and cleaned[10, 10]
    assert not cleaned[0, 5] and not cleaned[19, 19] and not cleaned[5, 14] and not cleaned[5, 15]
    # without the unknown mask the two cells are one 2-cell blob like any other
    assert despeckle(free, 2)[0][5, 14:16].all()


def test_zero_changes_nothing_and_a_grid_comes_back_as_a_grid():
    free = room()
    free[5, 5] = False
    cleaned, removed = despeckle(free, 0)
    assert removed == 0 and np.array_equal(cleaned, free)
    grid = OccupancyGrid(np.ascontiguousarray(free), 0.05, (0.0, 0.0, 0.0))
    cleaned_grid, removed = despeckle(grid, 1)
    assert isinstance(cleaned_grid, OccupancyGrid) and removed == 1
    np.testing.assert_array_equal(np.asarray(cleaned_grid.free_cells, bool), room())
    assert cleaned_grid.hash != grid.hash
    assert isolated_blobs(free, 1).sum() == 1


def write_map(tmp_path, free, name="lab", extra="", grey=None):
    """A map_server map of the bool mask ``free`` (image orientation); ``grey`` cells are unknown (205)."""
    image = np.where(free, 254, 0).astype(np.uint8)
    if grey is not None:
        image[grey] = 205
    Image.fromarray(image).save(tmp_path / f"{name}.png")
    y = tmp_path / f"{name}.yaml"
    y.write_text(f"image: {name}.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\noccupied_thresh: 0.65\n"
                 f"free_thresh: 0.196\n{extra}")
    return y


def speckled_room():
    free = room()
    free[5, 5] = False
    free[10, 10:12] = False
    free[20:22, 20:22] = False  # 2 x 2: 4 cells
    free[25, 5:10] = False  # 5 cells: not reported
    return free


def test_load_map_warns_once_when_off_and_counts(tmp_path):
    y = write_map(tmp_path, speckled_room())
    with pytest.warns(SupsafeWarning) as record:
        m = load_map(y)
    lines = [str(w.message) for w in record if "isolated blob" in str(w.message)]
    assert len(lines) == 1 and "\n" not in lines[0]
    assert lines[0].startswith(f"{y}: 3 isolated blobs of ≤ 4 cells in the free space (SLAM noise, or thin obstacles "
                               "such as chair legs) are walls for the kernel; --despeckle 4 treats them as noise")
    assert m.despeckle == 0 and m.speckles_removed == 0 and not m.free[-1 - 5, 5]


def test_load_map_despeckle_removes_only_the_small_blobs(tmp_path, recwarn):
    free = speckled_room()
    y = write_map(tmp_path, free)
    m2 = load_map(y, despeckle=2)
    m4 = load_map(y, despeckle=4)
    m0 = load_map(y, despeckle=0)  # said explicitly: obstacles, no warning
    assert not [w for w in recwarn if "isolated blob" in str(w.message)]
    assert (m2.speckles_removed, m4.speckles_removed, m0.speckles_removed) == (2, 3, 0)
    expected = free.copy()
    expected[5, 5] = True
    expected[10, 10:12] = True
    np.testing.assert_array_equal(m2.free, expected[::-1])
    expected[20:22, 20:22] = True
    np.testing.assert_array_equal(m4.free, expected[::-1])
    np.testing.assert_array_equal(m0.free, free[::-1])
    # the kernel cache is keyed by the grid's content: a despeckled map gets its own kernel file
    params = kernel_params("robust")
    assert len({m0.grid.hash, m2.grid.hash, m4.grid.hash}) == 3
    assert len({kernel_cache_path(m, params) for m in (m0, m2, m4)}) == 3


def test_the_yaml_may_say_despeckle_and_the_argument_wins(tmp_path, recwarn):
    y = write_map(tmp_path, speckled_room(), extra="despeckle: 2\n")
    assert load_map(y).speckles_removed == 2  # no "unknown yaml key" warning either
    assert load_map(y, despeckle=4).speckles_removed == 3
    assert not recwarn.list
    bad = write_map(tmp_path, speckled_room(), name="bad", extra="despeckle: two\n")
    with pytest.raises(SupsafeError, match="despeckle must be a non-negative integer"):
        load_map(bad)


def test_grey_next_to_a_blob_keeps_it(tmp_path, recwarn):
    free = room()
    free[5, 5] = False
    grey = np.zeros_like(free)
    grey[5, 6] = True
    free[5, 6] = False
    m = load_map(write_map(tmp_path, free, grey=grey), despeckle=4)
    assert m.speckles_removed == 0


def test_cli_despeckle_reaches_load_map(tmp_path, monkeypatch, capsys):
    seen = []

    def fake_load_map(*args, **kwargs):
        seen.append(kwargs.get("despeckle"))
        raise SupsafeError("stop here")

    monkeypatch.setattr("supsafe.track.maps.load_map", fake_load_map)
    y = write_map(tmp_path, speckled_room())
    assert main(["kernel", "build", str(y), "-o", str(tmp_path / "k.kernel"), "--despeckle", "2"]) == 2
    assert main(["kernel", "build", str(y), "-o", str(tmp_path / "k.kernel")]) == 2
    assert seen == [2, None]
    assert main(["kernel", "build", str(y), "-o", str(tmp_path / "k.kernel"), "--despeckle", "-1"]) == 2
    assert "--despeckle must be a non-negative integer, got -1" in capsys.readouterr().err
