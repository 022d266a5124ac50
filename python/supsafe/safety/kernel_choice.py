"""The default robust kernel's parameters, chosen per map so that the kernel covers the track.

Today's robust default (9 steering modes at 2 m/s) covers the paper's tracks and the shipped maps,
but on narrow lab hallways (0.7–1.6 m corridors) it comes out empty: the discretisation, not the
track, is what fails (issue 12). :func:`choose_kernel_params` therefore tries, in order,

    at 2.0 m/s: 9, 13, 17 modes, then 17 modes with 121 heading bins; the same at 1.5, then 1.0 m/s;
    then 1.0 m/s, 17 modes, 121 heading bins on finer cells (60, 80, then 120 cells per metre);
    last, 1.0 m/s, 17 modes, 241 heading bins at 80, then 120 cells per metre

(starting from ``base``'s speed, mode count, heading bins and cells) and keeps the first kernel whose
:func:`~supsafe.safety.coverage.centerline_coverage` reaches ``target_coverage``. Why this order:
the speed is what the car drives at — a slower kernel is a slower car on the whole track, for the
whole run — whereas finer steering and headings cost only build time and memory (states ∝ modes ×
headings, successor table ∝ modes² × headings). So every refinement is tried at a speed before the
next slower speed, and the result is the fastest kernel that covers the track, with the coarsest
bins at that speed. Finer heading bins come after the modes: each transition of the kernel's car can
lose up to half a heading bin of turning, which in a tight corridor adds up faster than the car can
correct it (measured on the narrow test tracks: a 1.2 m loop is covered at 2 m/s with 121 headings,
with 61 only from 1.5 m/s down; a 0.9 m corridor around 1.5 m-radius U-turns at 1 m/s only with 121).
Finer cells come last: they cost memory and time quadratically (80/m is 4x the states of 40/m), but in
a corridor under ~0.8 m or a hairpin near the
car's turning radius the cell extent is what empties the kernel (a 0.7 m loop and a 1.0 m hairpin of
0.95 m radius: empty at 40 cells/m, covered at 80 with 121 headings). The last three candidates are
for tight hairpins in narrow corridors: a 0.8 m corridor round U-turns of 1.0 m radius is empty at
120 cells/m and with 241 headings at 80 or 361 at 80, covered with 241 headings at 120 cells/m (98 %;
since the successor table samples both sides of the steering actuator's switches — before, 120
cells/m alone had covered it, by successors that missed some real ends). They cost the most
(hallway-64 at 120 cells/m: 10e9 states, 56 s, 4.7 GB), so they come only after everything else, and
a candidate of more than :data:`CHOICE_MAX_STATES` (:func:`estimated_states`) is skipped. A map the
default covers needs one build (the shipped maps, the paper's tracks); the worst case is seventeen,
most of them of kernels that empty within seconds. A steering × speed kernel is not among the candidates: measured
on the narrow test tracks that no constant candidate covered, its live form covers them no better (a
0.85 m hairpin and a 0.9 m loop: 0 % at 40 cells/m, with 0.5 or 0.25 m/s levels) — the spread of a
speed bin costs more than its slower levels gain — at several times the build time and memory.

If no candidate reaches the target, a :class:`KernelChoiceError` names the map coordinates of the
narrowest uncovered place of the best candidate and what would help (a lower speed than the minimum
tried, a wider passage there, a smaller margin) — never the unsound paper profile.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._core import KernelParams, ViabilityKernel
from ..errors import SupsafeError
from ..track.maps import TrackMap
from .coverage import Coverage, centerline_coverage, floor_percent
from .kernel import build_kernel

__all__ = [
    "DEFAULT_TARGET_COVERAGE",
    "CHOICE_MODES",
    "CHOICE_SPEEDS",
    "CHOICE_CELLS",
    "CHOICE_HEADINGS",
    "Attempt",
    "KernelChoice",
    "KernelChoiceError",
    "candidate_params",
    "choose_kernel_params",
    "describe_params",
    "empty_kernel_message",
    "estimated_states",
]

#: Fraction of the centerline a chosen kernel must cover.
DEFAULT_TARGET_COVERAGE = 0.9
#: Speeds [m/s] and mode counts tried, fastest and coarsest first (see the module docstring).
CHOICE_SPEEDS = (2.0, 1.5, 1.0)
CHOICE_MODES = (9, 13, 17)
#: Heading bins tried at each speed after the finest mode count.
CHOICE_HEADINGS = 121
#: Finer cells [1/m], tried last, at the slowest speed with the finest modes and headings.
CHOICE_CELLS = (60.0, 80.0, 120.0)
#: The last resort: twice the heading bins, at the finest cells but one, then the finest (see the
#: module docstring).
CHOICE_LAST_HEADINGS = 241
#: A candidate with more states than this (:func:`estimated_states`) is skipped: about 6 GB of peak
#: memory (hallway-64 at 120 cells/m, 8.8e9 states estimated, 10.1e9 built, peaked at 4.7 GB).
CHOICE_MAX_STATES = 12e9
#: Peak build memory per estimated state [bytes] (the same measurement).
_BYTES_PER_STATE = 0.53

Build = Callable[[KernelParams], tuple]


@dataclass(frozen=True)
class Attempt:
    """One candidate: its parameters, what it covered, its safe states and build time."""

    params: KernelParams
    coverage: Coverage
    safe_states: int
    build_s: float
    cached: bool = False

    @property
    def modes(self) -> int:
        return int(self.params.modes)

    @property
    def speed(self) -> float:
        return float(self.params.speed)

    def describe(self) -> str:
        return f"{describe_params(self.params)} {self.coverage.describe()}"


@dataclass(frozen=True)
class KernelChoice:
    """The chosen parameters, their kernel and coverage, and why (one reason per attempt)."""

    params: KernelParams
    kernel: ViabilityKernel
    coverage: Coverage
    attempts: tuple
    reasons: tuple
    target: float
    cached: bool = False  #: the choice was read from the cache (``reasons`` are the recorded ones)

    @property
    def modes(self) -> int:
        return int(self.params.modes)

    @property
    def speed(self) -> float:
        return float(self.params.speed)

    def describe(self) -> str:
        """One line: what was chosen and why."""
        head = f"kernel: {describe_params(self.params)}"
        if len(self.reasons) <= 1:
            return f"{head} ({self.reasons[0] if self.reasons else 'the default'})"
        # The rejected candidates' reasons are each a line of the build's progress (and all in
        # to_dict); one line names how many there were and the closest of them, the last.
        return (f"{head}, chosen because {self.reasons[-1]}, after {len(self.reasons) - 1} candidate(s) that did not "
                f"reach {self.target * 100:.0f} % (the last: {self.reasons[-2]})")

    def to_dict(self) -> dict:
        return {
            "modes": self.modes,
            "speed": self.speed,
            "speeds": int(self.params.speeds),
            "headings": int(self.params.headings),
            "cells_per_metre": float(self.params.cells_per_metre),
            "target_coverage": self.target,
            "coverage": self.coverage.fraction,
            "reasons": list(self.reasons),
            "cached": self.cached,
        }


class KernelChoiceError(SupsafeError):
    """No candidate covered the target; ``attempts`` holds what each covered."""

    def __init__(self, message: str, attempts: tuple) -> None:
        super().__init__(message)
        self.attempts = attempts


def describe_params(params: KernelParams) -> str:
    if params.speeds > 1:
        text = f"{params.modes} steering levels, {params.speeds} speeds to {params.speed:.1f} m/s"
    else:
        text = f"{params.modes} modes at {params.speed:.1f} m/s"
    if params.headings != KernelParams.robust().headings:
        text = f"{text}, {params.headings} headings"
    return text if params.cells_per_metre == 40.0 else f"{text}, {params.cells_per_metre:g} cells/m"


def candidate_params(base: KernelParams | None = None) -> list:
    """The parameters tried, in order: ``base`` with each (speed, modes, headings) of the module
    docstring's order that is no faster and no coarser than ``base`` (``base`` itself first), then the
    finer cells. A speed kernel as ``base`` is the only candidate: its speeds are chosen by the
    kernel itself."""
    base = base if base is not None else KernelParams.robust()
    if base.speeds > 1:
        base.validate()
        return [base]
    speeds = [float(base.speed)] + [v for v in CHOICE_SPEEDS if v < base.speed - 1e-9]
    modes = [int(base.modes)] + [m for m in CHOICE_MODES if m > base.modes]
    headings = int(base.headings)
    steps = [(m, headings) for m in modes]
    if CHOICE_HEADINGS > headings:
        steps.append((modes[-1], CHOICE_HEADINGS))
    finest_modes, finest_headings = steps[-1]
    cells = float(base.cells_per_metre)
    order = [(v, m, h, cells) for v in speeds for m, h in steps]
    finer = [c for c in CHOICE_CELLS if c > cells]
    order += [(speeds[-1], finest_modes, finest_headings, c) for c in finer]
    if CHOICE_LAST_HEADINGS > finest_headings and len(finer) >= 2:
        order += [(speeds[-1], finest_modes, CHOICE_LAST_HEADINGS, c) for c in finer[-2:]]
    out = []
    for v, m, h, c in order:
        p = KernelParams(**{**_fields(base), "modes": m, "speed": v, "headings": h, "cells_per_metre": c})
        p.validate()
        out.append(p)
    return out


def estimated_states(track_map: TrackMap, params: KernelParams) -> float:
    """About how many states a constant-speed kernel of ``params`` has on ``track_map``: cells over the
    free space's bounding box × heading bins × steering bins (the build's own box is the drivable
    cells', a little smaller)."""
    rows, cols = np.nonzero(np.asarray(track_map.free))
    if rows.size == 0:
        return 0.0
    side = track_map.resolution * float(params.cells_per_metre)
    cells = (rows.max() - rows.min() + 1) * side * (cols.max() - cols.min() + 1) * side
    return float(cells) * int(params.headings) * int(params.steer_bins) * int(params.speed_bins)


def _fields(params: KernelParams) -> dict:
    d = params.to_dict()
    d.pop("profile", None)
    d["vehicle"] = params.vehicle
    return d


def _build_fresh(track_map: TrackMap) -> Build:
    def build(params: KernelParams) -> tuple:
        t0 = time.perf_counter()
        kernel = build_kernel(track_map, params=params)
        return kernel, {"build_s": time.perf_counter() - t0, "cached": False}

    return build


def choose_kernel_params(
    track_map: TrackMap,
    *,
    base: KernelParams | None = None,
    target_coverage: float = DEFAULT_TARGET_COVERAGE,
    progress: Callable[[str], None] | None = None,
    build: Build | None = None,
) -> KernelChoice:
    """Choose the robust kernel's modes and speed for ``track_map`` (it needs a centerline; see the
    module docstring). ``progress(line)`` hears about each candidate before and after its build;
    ``build(params) -> (kernel, info)`` builds or fetches one (default: a fresh build; the cache
    passes its own). Raises :class:`KernelChoiceError` when nothing reaches ``target_coverage``."""
    if not 0.0 < target_coverage <= 1.0:
        raise SupsafeError(f"target_coverage must be in (0, 1], got {target_coverage}")
    base = base if base is not None else KernelParams.robust()
    if base.to_dict()["profile"] != "robust":
        raise SupsafeError("the kernel choice is for the robust profile only")
    build = build if build is not None else _build_fresh(track_map)
    say = progress if progress is not None else (lambda line: None)
    attempts: list = []
    best: tuple | None = None
    for k, params in enumerate(candidate_params(base)):
        states = estimated_states(track_map, params)
        if k > 0 and states > CHOICE_MAX_STATES:
            say(f"skipping {describe_params(params)}: about {states / 1e9:.0f}e9 states, "
                f"{_BYTES_PER_STATE * states / 1e9:.0f} GB to build (more than the choice's "
                f"{CHOICE_MAX_STATES / 1e9:.0f}e9)")
            continue
        say(f"building the robust kernel of {track_map.name} with {describe_params(params)} ...")
        kernel, info = build(params)
        coverage = centerline_coverage(kernel, track_map)
        attempt = Attempt(params, coverage, int(kernel.stats["safe_states"]),
                          float(info.get("build_s", 0.0)), bool(info.get("cached", False)))
        attempts.append(attempt)
        say(f"  {attempt.describe()} ({'cached' if attempt.cached else f'built in {attempt.build_s:.1f} s'})")
        if best is None or coverage.fraction > best[2].fraction:
            best = (params, kernel, coverage)
        if coverage.fraction >= target_coverage:
            return KernelChoice(params, kernel, coverage, tuple(attempts),
                                tuple(a.describe() for a in attempts), target_coverage)
    assert best is not None  # candidate_params always gives candidates: the loop ran
    raise KernelChoiceError(_nothing_covers(track_map, base, target_coverage, attempts, best[2]), tuple(attempts))


def _help(base: KernelParams, slowest: float, finest: float | None = None, headings: int | None = None) -> str:
    """What would help a kernel that covers too little: the choice names the slowest speed, the finest
    cells (``finest`` None: CHOICE_CELLS' last) and the most heading bins it tried, an explicit kernel
    its own."""
    headings = int(base.headings) if headings is None else headings
    if int(base.speeds) > 1:
        # Speed kernels: a live one needs narrow speed bins (more levels) as much as a lower top.
        helps = [f"a top speed below {slowest:.1f} m/s (--max-speed)",
                 f"more speed levels than {int(base.speeds)} (--speeds)", "a wider passage there"]
    else:
        helps = [f"a speed below {slowest:.1f} m/s (--speed)", "a wider passage there"]
    # Always worth naming: past the choice's candidates, heading bins are what helped most on the
    # tight hairpins tried (0.9 m wide of 0.9 m radius: 241 headings 0 %, 361 at 120 cells/m 88 %).
    helps.append(f"more heading bins than {headings} (--headings)")
    if base.margin > 0:
        helps.append(f"a smaller margin than {base.margin:g} m (--margin)")
    finest = max(CHOICE_CELLS[-1], float(base.cells_per_metre)) if finest is None else finest
    helps.append(f"finer cells than {finest:g} per metre (--cells-per-metre)")
    return ", ".join(helps[:-1]) + " or " + helps[-1]


def _nothing_covers(track_map: TrackMap, base: KernelParams, target: float, attempts: list, best: Coverage) -> str:
    where = best.narrowest_uncovered or best.narrowest_passage
    from ..track.check import car_width

    car = car_width(base)
    if 0.0 < where.width < car:  # no parameter helps there: say so first
        return (f"no robust kernel of map '{track_map.name}' covers {100 * target:.0f} % of the centerline: at "
                f"({where.x:.2f}, {where.y:.2f}) the passage is {where.width:.2f} m wide, narrower than the car "
                f"({car:.2f} m); no kernel parameter gets the car through there. Check the map (a box, or SLAM "
                f"noise: --despeckle) with supsafe map check MAP -o PNG (tried {len(attempts)} candidate(s))")
    slowest = min(a.speed for a in attempts)
    tried = ", ".join(f"{describe_params(a.params)}: {floor_percent(a.coverage.fraction)} %" for a in attempts)
    headings = max(int(a.params.headings) for a in attempts)
    return (
        f"no robust kernel of map '{track_map.name}' covers {100 * target:.0f} % of the centerline "
        f"(tried modes@speed: {tried}); the narrowest uncovered place is {where}{_tight_curve(track_map)}. "
        f"What would help: {_help(base, slowest, headings=headings)}"
    )


def _tight_curve(track_map: TrackMap) -> str:
    """A clause naming the centerline's tightest curve (as ``supsafe map check`` measures it), its width
    and the car's smallest turning radius: near that radius the car has little room to swing wide, and
    no candidate may cover it (a 0.9 m hairpin of 0.85 m radius is uncovered by every candidate, one of
    0.95 m by 1.0 m is covered)."""
    from ..track.check import smallest_turning_radius, tightest_curve

    line = track_map.centerline_array
    if line is None:  # the choice needs a centerline; an empty explicit kernel may have none
        return ""
    radius, x, y = tightest_curve(line)
    if not np.isfinite(radius):
        return ""
    nearest = int(np.argmin(np.hypot(line[:, 0] - x, line[:, 1] - y)))
    return (f"; the tightest curve of the centerline has radius {radius:.2f} m at ({x:.2f}, {y:.2f}), "
            f"{line[nearest, 2] + line[nearest, 3]:.2f} m wide (the car turns no tighter than "
            f"{smallest_turning_radius():.2f} m)")


def empty_kernel_message(kernel: ViabilityKernel, track_map: TrackMap) -> str:
    """One line for an empty kernel: which parameters, where the track is narrowest (when the map
    has a centerline) and what would help."""
    p = kernel.params
    head = f"the {p.to_dict()['profile']} kernel of map '{track_map.name}' ({describe_params(p)}) is empty"
    if kernel.stats["drivable_states"] == 0:
        return f"{head}: no state of the car fits on the track anywhere"
    if track_map.centerline_array is None:
        return (f"{head}: no state is recursively safe; what would help: a lower speed (--speed), more "
                "steering modes (--modes) or a wider track")
    where = centerline_coverage(kernel, track_map).narrowest_passage
    return (f"{head}: no state is recursively safe; the narrowest place of the centerline is {where}. "
            f"What would help: {_help(p, float(p.speed), finest=float(p.cells_per_metre))}")
