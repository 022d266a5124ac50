"""Where on the track a supervised training run's interventions happened, and when.

Read from the per-step log (:func:`supsafe.rl.step_log.read_log`): every row with ``intervened`` set
gives a place (the logged ``x``, ``y``: the pose after the step, at most one step's travel past the
decision) and a training step. Each place is projected onto the centerline (its arc length) so the
interventions can be counted per stretch of track; *early* means the first half of its run's steps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._core import Centerline

__all__ = ["InterventionPlaces", "intervention_places"]


@dataclass(frozen=True)
class InterventionPlaces:
    """The interventions of one or more runs on one track."""

    xy: np.ndarray  #: float [k, 2]: world x, y [m]
    step: np.ndarray  #: int [k]: the training step of each
    arc_length: np.ndarray  #: float [k]: where along the centerline [m]
    early: np.ndarray  #: bool [k]: in the first half of its run's steps
    steps: int  #: training steps of the longest run
    track_length: float  #: the centerline's closed length [m]

    @property
    def count(self) -> int:
        return int(len(self.step))

    def histogram(self, bin_m: float = 1.0) -> tuple:
        """``(edges, early, late)``: interventions per arc-length bin of about ``bin_m`` metres, in the
        first and the second half of training (``early.sum() + late.sum() == count``)."""
        n_bins = max(1, int(round(self.track_length / bin_m)))
        edges = np.linspace(0.0, self.track_length, n_bins + 1)
        which = np.clip(np.searchsorted(edges, self.arc_length, side="right") - 1, 0, n_bins - 1)
        early = np.bincount(which[self.early], minlength=n_bins)
        late = np.bincount(which[~self.early], minlength=n_bins)
        return edges, early, late

    def busiest(self, bin_m: float = 1.0) -> dict | None:
        """The arc-length bin with the most interventions: ``s`` (its centre), ``x``, ``y`` (its
        intervention nearest that centre) and ``count``; None without interventions."""
        if self.count == 0:
            return None
        edges, early, late = self.histogram(bin_m)
        k = int(np.argmax(early + late))
        centre = 0.5 * (edges[k] + edges[k + 1])
        nearest = int(np.argmin(np.abs(self.arc_length - centre)))
        return {"s": float(centre), "x": float(self.xy[nearest, 0]), "y": float(self.xy[nearest, 1]),
                "count": int(early[k] + late[k])}


def intervention_places(logs: Sequence[Mapping], centerline: Centerline) -> InterventionPlaces:
    """The interventions of ``logs`` (per-step logs of runs on the track of ``centerline``). Rows with
    a non-finite pose are left out."""
    xy, steps, early = [], [], []
    longest = 0
    for log in logs:
        step = np.asarray(log["step"], dtype=np.int64)
        if len(step) == 0:
            continue
        first, last = int(step.min()), int(step.max())
        longest = max(longest, last - first + 1)
        hit = np.asarray(log["intervened"], dtype=bool)
        pos = np.column_stack([np.asarray(log["x"], dtype=float), np.asarray(log["y"], dtype=float)])
        hit &= np.isfinite(pos).all(axis=1)
        xy.append(pos[hit])
        steps.append(step[hit])
        early.append(step[hit] - first < (last - first + 1) / 2.0)
    pts = np.concatenate(xy) if xy else np.zeros((0, 2))
    arc = np.asarray(centerline.project_many(pts)[0], dtype=float) if len(pts) else np.zeros(0)
    return InterventionPlaces(
        xy=pts,
        step=np.concatenate(steps) if steps else np.zeros(0, dtype=np.int64),
        arc_length=arc,
        early=np.concatenate(early) if early else np.zeros(0, dtype=bool),
        steps=longest,
        track_length=float(centerline.length),
    )
