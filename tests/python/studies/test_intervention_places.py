"""Where the interventions were: a per-step log written and read back as training writes it, driven
around the square loop with interventions placed on known straights early and late in training;
the counts per stretch of centerline add up to the log's interventions, and the figure is drawn."""

from __future__ import annotations

import numpy as np
import pytest

from square_loop_map import CORRIDOR, SIDE, write_square_loop
from supsafe.rl.step_log import LOG_COLUMNS, StepLog, read_log
from supsafe.studies.intervention_places import intervention_places
from supsafe.studies.plots import plot_interventions
from supsafe.track.maps import load_map

STRAIGHT = SIDE - CORRIDOR  # each straight's length along the centerline


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return load_map(write_square_loop(tmp_path_factory.mktemp("loop")), require_centerline=True)


def _write_log(path, centerline, steps, intervene):
    """A log of ``steps`` steps at 0.2 m per step along the centerline; ``intervene(step, s)`` flags a step."""
    log = StepLog(path, "csv")
    for step in range(steps):
        s = (0.2 * step) % centerline.length
        x, y = centerline.point_at(s)
        hit = bool(intervene(step, s))
        row = dict(step=step, episode=0, agent_steer=0.0, applied_steer=0.0, applied_speed=2.0, intervened=hit,
                   status="intervened" if hit else "safe", reward=-1.0 if hit else 0.0, terminated=False,
                   truncated=False, collision=False, x=float(x), y=float(y), yaw=0.0, speed=2.0, laps=0,
                   progress=0.2 * step)
        log.add(tuple(row[c] for c in LOG_COLUMNS))
    log.close()
    return read_log(path)


def test_counts_per_stretch_add_up_to_the_logs_interventions(loop, tmp_path):
    centerline = loop.centerline
    # Early (first 500 of 1000 steps): every 5th step on the right straight; late: every 10th on the top one.
    def intervene(step, s):
        if step < 500:
            return step % 5 == 0 and STRAIGHT < s < 2 * STRAIGHT
        return step % 10 == 0 and 2 * STRAIGHT < s < 3 * STRAIGHT

    log = _write_log(tmp_path / "log.csv", centerline, 1000, intervene)
    # Another seed: one late intervention, on the top straight.
    second = _write_log(tmp_path / "second.csv", centerline, 1000, lambda step, s: step == 930)
    places = intervention_places([log, second], centerline)
    total = int(log["intervened"].sum() + second["intervened"].sum())
    assert total >= 40 and places.count == total and places.steps == 1000
    edges, early, late = places.histogram(bin_m=1.0)
    assert len(edges) == round(centerline.length) + 1 and edges[-1] == pytest.approx(centerline.length)
    assert early.sum() + late.sum() == total
    assert early.sum() == int(log["intervened"][:500].sum())  # the second log's one is late
    centres = 0.5 * (edges[:-1] + edges[1:])
    assert np.all((centres[early > 0] > STRAIGHT - 1) & (centres[early > 0] < 2 * STRAIGHT + 1))
    assert np.all((centres[late > 0] > 2 * STRAIGHT - 1) & (centres[late > 0] < 4 * STRAIGHT))
    busiest = places.busiest(bin_m=1.0)
    assert busiest is not None and STRAIGHT <= busiest["s"] <= 2 * STRAIGHT  # the early ones are denser
    assert busiest["count"] == int((early + late).max())

    png = plot_interventions(loop, [log, second], tmp_path / "interventions.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_a_run_without_interventions_still_gets_its_figure(loop, tmp_path):
    log = _write_log(tmp_path / "log.csv", loop.centerline, 50, lambda step, s: False)
    places = intervention_places([log], loop.centerline)
    assert places.count == 0 and places.busiest() is None
    assert places.histogram()[1].sum() == 0
    assert plot_interventions(loop, [log], tmp_path / "none.png").stat().st_size > 10_000
