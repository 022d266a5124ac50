"""The per-map choice of the robust kernel's parameters, its cache, and the cache keyed by content."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.safety.coverage import centerline_coverage
from supsafe.safety.kernel import build_kernel, kernel_params
from supsafe.safety.kernel_cache import get_kernel, kernel_cache_path
from supsafe.safety.kernel_choice import (
    KernelChoiceError,
    candidate_params,
    choose_kernel_params,
    describe_params,
    empty_kernel_message,
    estimated_states,
)
from supsafe.track.generator import write_track
from supsafe.track.maps import load_map
from supsafe.track.narrow import hairpin_loop, narrow_loop


@pytest.fixture(scope="module")
def narrow(tmp_path_factory):
    """A 1.2 m loop: empty with 9 modes at 2 m/s, covered at 1.5 m/s (both built once)."""
    out = tmp_path_factory.mktemp("choice") / "narrow"
    write_track(narrow_loop(1.2, 30.0, seed=2), out)
    track = load_map(out.with_suffix(".yaml"), require_centerline=True)
    empty = build_kernel(track, params=kernel_params("robust"))
    covered = build_kernel(track, params=kernel_params("robust", speed=1.5))
    return track, empty, covered


def test_candidates_go_through_modes_before_slowing_down_and_refine_cells_last():
    candidates = candidate_params()
    order = [(p.speed, p.modes, p.headings, p.cells_per_metre) for p in candidates]
    assert order[:5] == [(2.0, 9, 61, 40.0), (2.0, 13, 61, 40.0), (2.0, 17, 61, 40.0), (2.0, 17, 121, 40.0),
                         (1.5, 9, 61, 40.0)]
    assert order[-6:] == [(1.0, 17, 121, 40.0), (1.0, 17, 121, 60.0), (1.0, 17, 121, 80.0), (1.0, 17, 121, 120.0),
                          (1.0, 17, 241, 80.0), (1.0, 17, 241, 120.0)] and len(order) == 17
    assert all(p.speeds == 1 for p in candidates)
    # A speed kernel as the base is taken as it is.
    assert len(candidate_params(kernel_params("robust", speeds=3, speed=1.5))) == 1
    assert [(p.speed, p.modes, p.headings) for p in candidate_params(kernel_params("robust", speed=1.5, modes=17))][
        :3] == [(1.5, 17, 61), (1.5, 17, 121), (1.0, 17, 61)]


def test_finer_headings_cover_a_hairpin_that_the_default_headings_leave_empty(tmp_path):
    # Why the choice refines headings: a 0.9 m corridor around 1.5 m radius U-turns is drivable (pure
    # pursuit drives even 0.85 m-radius ones of that width 0.1 m clear of the walls at 1 m/s), but with
    # 61 heading bins each transition loses up to half a bin of turning and the kernel empties; 121
    # bins cover it (about 3 s of builds).
    write_track(hairpin_loop(1.5, 0.9, 1.0), tmp_path / "hairpin")
    track = load_map(tmp_path / "hairpin.yaml", require_centerline=True)
    coarse = build_kernel(track, params=kernel_params("robust", speed=1.0, modes=17))
    fine = build_kernel(track, params=kernel_params("robust", speed=1.0, modes=17, headings=121))
    assert coarse.stats["safe_states"] == 0 and centerline_coverage(fine, track).fraction >= 0.9
    assert "more heading bins than 61 (--headings)" in empty_kernel_message(coarse, track)
    assert describe_params(fine.params) == "17 modes at 1.0 m/s, 121 headings"


def test_the_first_candidate_that_covers_is_kept_with_its_reasons(narrow):
    track, empty, covered = narrow
    assert centerline_coverage(empty, track).fraction == 0.0
    assert centerline_coverage(covered, track).fraction >= 0.9
    asked = []

    def build(params):  # the slower kernel covers; everything at 2 m/s is (as measured) empty
        asked.append((params.modes, params.speed))
        return (covered if params.speed < 2.0 else empty), {"build_s": 0.0}

    lines = []
    choice = choose_kernel_params(track, progress=lines.append, build=build)
    assert asked == [(9, 2.0), (13, 2.0), (17, 2.0), (17, 2.0), (9, 1.5)]
    assert (choice.modes, choice.speed) == (9, 1.5) and choice.kernel is covered
    assert choice.reasons[0].startswith("9 modes at 2.0 m/s covered 0 % of the centerline: narrowest uncovered place (")
    assert "m wide" in choice.reasons[0] and "9 modes at 1.5 m/s covered 100 %" in choice.reasons[-1]
    assert "chosen because" in choice.describe() and any("building" in line for line in lines)
    # one line that names the rejected candidates' count and the last of them, not all their reasons
    assert "after 4 candidate(s) that did not reach 90 % (the last: 17 modes at 2.0 m/s, 121 headings covered 0 %" \
        in choice.describe()
    assert choice.describe().count("covered 0 %") == 1


def test_nothing_covers_names_where_and_what_would_help_never_the_paper_profile(narrow):
    track, empty, _ = narrow
    with pytest.raises(KernelChoiceError) as info:
        choose_kernel_params(track, build=lambda params: (empty, {"build_s": 0.0}))
    message = str(info.value)
    assert "narrowest uncovered place is (" in message and "m wide" in message
    assert "a speed below 1.0 m/s" in message and "paper" not in message
    # past the last candidate (241 headings) more heading bins are still named: they helped most
    assert "more heading bins than 241 (--headings)" in message
    assert len(info.value.attempts) == 17
    assert "paper" not in empty_kernel_message(empty, track) and "What would help" in empty_kernel_message(empty, track)


def test_a_candidate_too_big_to_build_is_skipped_with_a_line(narrow, monkeypatch):
    import supsafe.safety.kernel_choice as choice

    track, empty, covered = narrow
    # the loop's 120 cells/m candidates are about 2e9 states: with a 1e9 budget they are skipped
    assert 1e9 < estimated_states(track, candidate_params()[-3]) < 4e9
    monkeypatch.setattr(choice, "CHOICE_MAX_STATES", 1e9)
    lines, built = [], []

    def build(params):
        built.append(params.cells_per_metre)
        return empty, {"build_s": 0.0}

    with pytest.raises(KernelChoiceError) as info:
        choose_kernel_params(track, build=build, progress=lines.append)
    assert 120.0 not in built and len(info.value.attempts) == len(built) < 17
    assert any(line.startswith("skipping 17 modes at 1.0 m/s, 121 headings, 120 cells/m: about ") for line in lines)


def test_an_empty_explicit_kernel_names_its_own_cells_and_for_speed_kernels_the_speed_options(narrow):
    track, empty, _ = narrow
    assert "finer cells than 40 per metre" in empty_kernel_message(empty, track)
    # A coarse live speed kernel of the same loop is empty too (a second or two to build).
    coarse = build_kernel(track, params=kernel_params("robust", speeds=2, speed=2.0, cells_per_metre=10, modes=3))
    assert coarse.stats["safe_states"] == 0
    message = empty_kernel_message(coarse, track)
    assert "a top speed below 2.0 m/s (--max-speed)" in message and "more speed levels than 2 (--speeds)" in message
    assert "finer cells than 10 per metre" in message and "(--speed)" not in message


def test_the_default_map_keeps_todays_kernel_and_a_cached_choice_does_not_rebuild(tmp_path):
    track = load_map("lab17")
    kernel, info = get_kernel(track, cache_dir=tmp_path, say=None)
    choice = info["choice"]
    assert (choice.modes, choice.speed, len(choice.attempts)) == (9, 2.0, 1)
    assert choice.params == kernel_params("robust") and not info["cached"]
    again, info = get_kernel(track, cache_dir=tmp_path, say=None)
    assert info["cached"] and info["choice"].cached and again.stats["safe_states"] == kernel.stats["safe_states"]


def test_a_renamed_copy_of_a_map_hits_the_cache(tmp_path):
    track = load_map("lab17")
    params = kernel_params("paper")
    _, info = get_kernel(track, params, cache_dir=tmp_path / "cache", say=None)
    assert not info["cached"]
    copy = tmp_path / "copy"
    copy.mkdir()
    src = track.yaml_path.parent
    text = track.yaml_path.read_text().replace("lab17.png", "renamed.png")
    (copy / "renamed.yaml").write_text(text)
    shutil.copy(src / "lab17.png", copy / "renamed.png")
    shutil.copy(src / "lab17_centerline.csv", copy / "renamed_centerline.csv")
    renamed = load_map(copy / "renamed.yaml")
    _, again = get_kernel(renamed, params, cache_dir=tmp_path / "cache", say=None)
    assert again["cached"] and again["path"] == info["path"] == kernel_cache_path(renamed, params, tmp_path / "cache")


def test_an_unwritable_cache_builds_in_memory_with_one_warning_line(tmp_path, capsys):
    track = load_map("lab17")
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    cache = blocker / "kernels"  # under a regular file: no one can create it, root included
    lines = []
    kernel, info = get_kernel(track, kernel_params("paper"), cache_dir=cache, say=lines.append)
    assert not kernel.empty and info["path"] is None
    warnings = [line for line in lines if "warning" in line]
    assert len(warnings) == 1 and str(cache) in warnings[0] and "kept in memory" in warnings[0]
    get_kernel(track, kernel_params("paper"), cache_dir=cache, say=lines.append)
    assert len([line for line in lines if "warning" in line]) == 1  # once per folder


def test_the_choice_is_for_the_robust_profile(narrow):
    track, _, _ = narrow
    with pytest.raises(SupsafeError, match="robust profile only"):
        choose_kernel_params(track, base=kernel_params("paper"))


def test_the_cached_choice_is_keyed_by_the_centerline_too(tmp_path):
    # Coverage is measured along the centerline: the same map with another centerline must choose again.
    import dataclasses

    from supsafe._core import Centerline
    from supsafe.safety.kernel_cache import choice_cache_path

    track = load_map("lab17")
    line = track.centerline_array.copy()
    line[:, 1] += 0.05
    moved = dataclasses.replace(track, centerline=Centerline(line[:, :2], line[:, 2:4]), centerline_array=line)
    base = kernel_params("robust")
    assert choice_cache_path(track, base, 0.9, tmp_path) == choice_cache_path(load_map("lab17"), base, 0.9, tmp_path)
    assert choice_cache_path(moved, base, 0.9, tmp_path) != choice_cache_path(track, base, 0.9, tmp_path)


def test_coverage_percentages_round_down_so_a_shortfall_never_reads_as_the_target():
    from supsafe.safety.coverage import floor_percent

    assert floor_percent(0.8957) == 89 and floor_percent(0.9) == 90 and floor_percent(1.0) == 100
    assert floor_percent(0.0) == 0 and floor_percent(0.99999) == 99


def test_a_passage_narrower_than_the_car_is_named_as_what_no_parameter_fixes(tmp_path):
    """A box leaving 0.25 m of a 0.8 m corridor: the error says the car does not fit there, not which
    parameters to try."""
    from PIL import Image

    from supsafe.track.centerline_extraction import extract_centerline, write_centerline_csv

    res, w = 0.05, 0.8
    yy, xx = (np.mgrid[0:100, 0:180] + 0.5) * res
    yy = yy[::-1]
    free = (xx > 0.5) & (xx < 8.5) & (yy > 0.5) & (yy < 4.5) & ~(
        (xx > 0.5 + w) & (xx < 8.5 - w) & (yy > 0.5 + w) & (yy < 4.5 - w))
    free &= ~((xx > 4.0) & (xx < 4.3) & (yy < 0.5 + w - 0.25))
    Image.fromarray(np.where(free, 254, 0).astype(np.uint8)).save(tmp_path / "ring.png")
    yaml = tmp_path / "ring.yaml"
    yaml.write_text("image: ring.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\noccupied_thresh: 0.65\n"
                    "free_thresh: 0.196\n")
    write_centerline_csv(tmp_path / "ring_centerline.csv", extract_centerline(load_map(yaml)))
    track = load_map(yaml, require_centerline=True)
    empty = build_kernel(track, params=kernel_params("robust", speed=2.0, modes=9))
    assert empty.stats["safe_states"] == 0
    with pytest.raises(KernelChoiceError) as info:
        choose_kernel_params(track, build=lambda params: (empty, {"build_s": 0.0}))
    message = str(info.value)
    assert "narrower than the car (0.31 m); no kernel parameter gets the car through there" in message
    assert "What would help" not in message and "paper" not in message
