"""Figures of training runs and test laps (PNG). Uses matplotlib's object API with the Agg canvas,
so it never touches pyplot's global state or needs a display; nothing here runs inside a loop."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import SupsafeError
from ..safety.along_track import AlongTrack, kernel_along_track
from .intervention_places import intervention_places

__all__ = [
    "window_sums",
    "plot_training_rewards",
    "plot_lap_metrics",
    "plot_steering",
    "plot_trajectories",
    "plot_reward_windows",
    "plot_interventions",
    "plot_kernel_along_track",
    "plot_speed_paths",
    "plot_lap_time_bars",
    "plot_interventions_over_training",
]

_COLOURS = {"baseline": "tab:red", "supervisor": "tab:blue"}
_LABELS = {"baseline": "baseline (conventional)", "supervisor": "supervisor (reformulated)"}
_AGENT_LABELS = {"baseline": "baseline agent", "supervisor": "agent trained with the supervisor"}


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    return path


def _in_map_frame(ax, artist, origin) -> None:
    """Draw ``artist`` (given in map-frame metres offset by the origin's x, y) rotated by the map
    origin's yaw, as the world sees it."""
    ox, oy, yaw = (float(v) for v in origin[:3])
    if yaw:
        from matplotlib.transforms import Affine2D

        artist.set_transform(Affine2D().rotate_around(ox, oy, yaw) + ax.transData)


def _draw_map(ax, track_map) -> None:
    """The map image (free light, walls dark) and the centerline dashed, in world coordinates."""
    img = np.asarray(track_map.image)
    h, w = img.shape
    ox, oy = track_map.origin[0], track_map.origin[1]
    res = track_map.resolution
    im = ax.imshow(img, cmap="gray", origin="upper", extent=(ox, ox + w * res, oy, oy + h * res), vmin=0, vmax=255)
    _in_map_frame(ax, im, track_map.origin)
    if track_map.centerline_array is not None:
        c = track_map.centerline_array
        ax.plot(np.r_[c[:, 0], c[0, 0]], np.r_[c[:, 1], c[0, 1]], "--", color="0.6", lw=0.6)


def _zoom_to_track(ax, track_map, pad: float = 1.0) -> None:
    """Axis limits around the centerline (the map image may hold much more than the track)."""
    if track_map.centerline_array is None:
        return
    c = np.asarray(track_map.centerline_array)[:, :2]
    width = float(np.max(track_map.centerline_array[:, 2:4])) if track_map.centerline_array.shape[1] >= 4 else 0.0
    ax.set_xlim(c[:, 0].min() - width - pad, c[:, 0].max() + width + pad)
    ax.set_ylim(c[:, 1].min() - width - pad, c[:, 1].max() + width + pad)


def window_sums(values: np.ndarray, window: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """(step at the end of each full window, sum over the window) — e.g. the reward per 20 steps."""
    v = np.asarray(values, dtype=float)
    n = len(v) // window
    if n == 0:
        return np.zeros(0), np.zeros(0)
    sums = v[: n * window].reshape(n, window).sum(axis=1)
    return (np.arange(1, n + 1) * window).astype(float), sums


def _smooth(y: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(y) < k:
        return y
    kernel = np.ones(k) / k
    pad = np.concatenate([np.full(k - 1, y[0]), y])
    return np.convolve(pad, kernel, mode="valid")


def plot_training_rewards(runs: Sequence[Mapping], path, window: int = 20, smooth: int = 10) -> Path:
    """Reward per ``window`` steps during training: one column per map, one row per method present
    (the supervisor's intervention reward, -1 per intervention, on top; the baseline's shaped reward
    below, on its own step axis since it trains for longer). The line is the mean over seeds
    (smoothed over ``smooth`` windows), the band the min–max over seeds.

    ``runs``: mappings with ``map``, ``method``, ``seed`` and ``reward`` (per-step rewards)."""
    maps = sorted({r["map"] for r in runs})
    methods = [m for m in ("supervisor", "baseline") if any(r["method"] == m for r in runs)]
    ncols, nrows = max(len(maps), 1), max(len(methods), 1)
    fig = _figure(4.0 * ncols, 2.9 * nrows)
    for row, method in enumerate(methods):
        for col, name in enumerate(maps):
            ax = fig.add_subplot(nrows, ncols, row * ncols + col + 1)
            group = [r for r in runs if r["map"] == name and r["method"] == method]
            curves = [window_sums(r["reward"], window) for r in group]
            n = min((len(c[1]) for c in curves), default=0)
            if n:
                x = curves[0][0][:n]
                ys = np.stack([_smooth(c[1][:n], smooth) for c in curves])
                ax.plot(x, ys.mean(axis=0), color=_COLOURS[method], lw=1.2, label=_LABELS[method])
                ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=_COLOURS[method], alpha=0.2, lw=0)
            ax.axhline(0.0, color="k", lw=0.5)
            if row == 0:
                ax.set_title(name.upper() if len(name) == 3 else name)
            if row == nrows - 1:
                ax.set_xlabel("training step")
            if col == 0:
                what = "intervention reward" if method == "supervisor" else "reward"
                ax.set_ylabel(f"{what} / {window} steps")
                ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def plot_lap_metrics(results: Sequence[Mapping], path, paper: Mapping | None = None) -> Path:
    """Normalised lap time and success rate per map and method: bars at the mean over seeds, error
    bars from the min to the max. ``results``: mappings with ``map``, ``method`` and the evaluation's
    ``normalised_lap_time`` (may be None) and ``success_rate``. ``paper`` optionally maps
    ``(map, method) -> success rate`` drawn as markers."""
    maps = sorted({r["map"] for r in results})
    fig = _figure(max(6.0, 1.6 * len(maps) + 2.5), 3.4)
    # Normalised lap times exist only for the paper's maps; elsewhere show the lap time itself.
    has_nlt = any(r.get("normalised_lap_time") is not None for r in results)
    first = ("normalised_lap_time", "normalised lap time") if has_nlt else ("lap_time_s", "lap time [s]")
    metrics = (first, ("success_rate", "success rate"))
    x = np.arange(len(maps))
    for k, (key, label) in enumerate(metrics):
        ax = fig.add_subplot(1, 2, k + 1)
        for m_idx, method in enumerate(("baseline", "supervisor")):
            means: list[float] = []
            lo: list[float] = []
            hi: list[float] = []
            for name in maps:
                vals = [r[key] for r in results
                        if r["map"] == name and r["method"] == method and r.get(key) is not None]
                vals = [v for v in vals if np.isfinite(v)]
                if vals:
                    means.append(float(np.mean(vals)))
                    lo.append(float(np.mean(vals) - np.min(vals)))
                    hi.append(float(np.max(vals) - np.mean(vals)))
                else:
                    means.append(np.nan)
                    lo.append(0.0)
                    hi.append(0.0)
            offs = x + (m_idx - 0.5) * 0.38
            if key == "success_rate":
                ax.bar(offs, means, width=0.36, color=_COLOURS[method], label=_LABELS[method], alpha=0.85,
                       yerr=np.array([lo, hi]), capsize=3)
            else:  # lap times sit near 1: markers, so that no axis offset exaggerates the bars
                ax.errorbar(offs, means, yerr=np.array([lo, hi]), fmt="o", color=_COLOURS[method],
                            label=_LABELS[method], capsize=3)
            if paper and key == "success_rate":
                pts = [(o, paper.get((name, method))) for o, name in zip(offs, maps)]
                pts = [(o, v) for o, v in pts if v is not None]
                if pts:
                    ax.scatter([p[0] for p in pts], [p[1] for p in pts], marker="*", color="k", zorder=3,
                               s=40, label="paper" if m_idx == 1 else None)
        ax.set_xticks(x)
        ax.set_xticklabels([m.upper() if len(m) == 3 else m for m in maps])
        ax.set_ylabel(label)
        if key == "success_rate":
            ax.set_ylim(0, 1.05)
        ax.legend(fontsize=7)
    return _save(fig, path)


def plot_steering(log: Mapping, path, windows: Iterable[tuple[int, int]] | None = None) -> Path:
    """Agent vs applied steering of a supervised run over one or more step windows (default: the
    first 200 steps and the last 200), interventions marked."""
    steps = np.asarray(log["step"])
    n = len(steps)
    if windows is None:
        windows = [(0, min(200, n))] + ([(max(0, n - 200), n)] if n > 400 else [])
    windows = list(windows)
    fig = _figure(9.0, 2.6 * len(windows))
    for k, (a, b) in enumerate(windows):
        ax = fig.add_subplot(len(windows), 1, k + 1)
        s = slice(a, b)
        ax.plot(steps[s], log["agent_steer"][s], color="tab:orange", lw=1.0, label="agent")
        ax.plot(steps[s], log["applied_steer"][s], color="tab:blue", lw=1.0, label="applied")
        hit = np.asarray(log["intervened"][s], dtype=bool)
        if hit.any():
            ax.scatter(steps[s][hit], np.asarray(log["applied_steer"][s])[hit], color="tab:red", s=8, zorder=3,
                       label="intervention")
        ax.set_ylabel("steering [rad]")
        ax.set_xlim(steps[a] if a < n else 0, steps[b - 1] if b > 0 else 1)
        if k == len(windows) - 1:
            ax.set_xlabel("training step")
        if k == 0:
            ax.legend(fontsize=7, loc="upper right", ncol=3)
    return _save(fig, path)


def plot_trajectories(track_map, trajectories: Mapping[str, Sequence[np.ndarray]], path,
                      crashes: Mapping[str, Sequence[np.ndarray]] | None = None, *,
                      title: str = "test laps (supervisor removed)", colours: Mapping[str, str] | None = None,
                      labels: Mapping[str, str] | None = None, line_width: float = 0.8, alpha: float = 0.7) -> Path:
    """Driven paths (arrays [N, 2] of x, y) over the map image, one colour per label (``colours``,
    ``labels``: per-label overrides of the defaults), crash points marked x."""
    colour_of = {**_COLOURS, **(colours or {})}
    label_of = {**_AGENT_LABELS, **(labels or {})}
    fig = _figure(6.5, 5.5)
    ax = fig.add_subplot(1, 1, 1)
    _draw_map(ax, track_map)
    cycle = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange"]
    all_pts = []
    for k, (label, paths) in enumerate(trajectories.items()):
        col = colour_of.get(label, cycle[k % len(cycle)])
        for i, p in enumerate(paths):
            p = np.asarray(p)
            if len(p):
                all_pts.append(p[:, :2])
                ax.plot(p[:, 0], p[:, 1], color=col, lw=line_width, alpha=alpha,
                        label=label_of.get(label, label) if i == 0 else None)
        if crashes and crashes.get(label) is not None and len(crashes[label]):
            pts = np.asarray(crashes[label])
            ax.scatter(pts[:, 0], pts[:, 1], marker="x", color=col, s=30, zorder=3)
    if all_pts:
        pts = np.concatenate(all_pts)
        pad = 1.0
        ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
        ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if trajectories:
        ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def plot_reward_windows(rewards: Mapping[str, np.ndarray], path, *, title: str, colours: Mapping[str, str],
                        labels: Mapping[str, str], window: int = 20) -> Path:
    """Reward summed per ``window`` steps of each run (name -> per-step rewards), one line each."""
    fig = _figure(7.0, 3.2)
    ax = fig.add_subplot(1, 1, 1)
    for name, values in rewards.items():
        x, y = window_sums(values, window)
        ax.plot(x, y, color=colours[name], lw=1.2, marker="o", ms=2.5, label=labels[name])
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("training step (10 Hz)")
    ax.set_ylabel(f"reward / {window} steps")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def plot_interventions(track_map, logs: Sequence[Mapping], path, *, bin_m: float = 1.0,
                       title: str = "interventions in training") -> Path:
    """Where the supervisor intervened during training (``logs``: per-step logs of runs on
    ``track_map``): left, each intervention on the map coloured by its training step over the
    driven paths; right, interventions per ``bin_m`` metres of centerline, first half of training
    against second half."""
    if track_map.centerline is None:
        raise SupsafeError(f"map '{track_map.name}' has no centerline: interventions cannot be placed along it")
    places = intervention_places(logs, track_map.centerline)
    fig = _figure(12.0, 5.0)
    ax = fig.add_subplot(1, 2, 1)
    _draw_map(ax, track_map)
    for log in logs:
        x, y = np.asarray(log["x"], dtype=float), np.asarray(log["y"], dtype=float)
        jump = np.flatnonzero(np.hypot(np.diff(x), np.diff(y)) > 1.0) + 1  # a reset: no line across
        ax.plot(np.insert(x, jump, np.nan), np.insert(y, jump, np.nan), color="tab:blue", lw=0.3, alpha=0.25)
    if places.count:
        dots = ax.scatter(places.xy[:, 0], places.xy[:, 1], c=places.step, cmap="viridis", s=9, zorder=3,
                          vmin=0, vmax=max(places.steps - 1, 1), edgecolors="none")
        fig.colorbar(dots, ax=ax, shrink=0.8, label="training step of the intervention")
    _zoom_to_track(ax, track_map)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    n_early = int(places.early.sum())
    ax.set_title(f"{title}: {places.count} ({n_early} early, {places.count - n_early} late)", fontsize=8)
    hist = fig.add_subplot(1, 2, 2)
    edges, early, late = places.histogram(bin_m)
    widths = np.diff(edges)
    hist.bar(edges[:-1], early, width=widths, align="edge", color="tab:orange", alpha=0.8,
             label=f"first half of training ({n_early})")
    hist.bar(edges[:-1], late, width=widths, align="edge", bottom=early, color="tab:purple", alpha=0.8,
             label=f"second half ({places.count - n_early})")
    hist.set_xlim(0.0, places.track_length)
    hist.set_xlabel(f"arc length along the centerline [m] (bins of {widths[0]:.2f} m)")
    hist.set_ylabel("interventions")
    hist.legend(fontsize=7, loc="upper right")
    busiest = places.busiest(bin_m)
    if busiest is not None:
        hist.set_title(f"most: {busiest['count']} around s = {busiest['s']:.1f} m "
                       f"(x {busiest['x']:.1f}, y {busiest['y']:.1f})", fontsize=8)
    return _save(fig, path)


def plot_kernel_along_track(kernel, track_map, path, *, along: AlongTrack | None = None,
                            bin_m: float = 0.5) -> Path:
    """The kernel over the track, sliced along the track direction (:mod:`supsafe.safety.along_track`):
    above, per cell the share of steering bins safe at the heading bin nearest the local track
    direction (grey: none); below, along the centerline, the width of the track with a safe bin
    against the track's width. ``along`` reuses a slice already computed."""
    if along is None:
        along = kernel_along_track(kernel, track_map)
    fig = _figure(8.0, 8.5)
    grid_spec = fig.add_gridspec(2, 1, height_ratios=(3.0, 1.1))
    ax = fig.add_subplot(grid_spec[0])
    _draw_map(ax, track_map)
    nx, ny = along.shape
    ox, oy = along.origin[0], along.origin[1]
    cs = along.cell_size
    extent = (ox, ox + nx * cs, oy, oy + ny * cs)
    img = along.image().T
    none = np.where(img == 0.0, 1.0, np.nan)  # track cells with no safe bin: grey, apart from the scale
    grey = ax.imshow(none, origin="lower", extent=extent, cmap="Greys", vmin=0.0, vmax=2.0, interpolation="nearest")
    share = ax.imshow(np.where(img > 0.0, img, np.nan), origin="lower", extent=extent, cmap="RdYlGn", vmin=0.0,
                      vmax=1.0, interpolation="nearest")
    _in_map_frame(ax, grey, along.origin)
    _in_map_frame(ax, share, along.origin)
    bins = f"{along.bins} steering bin" + ("s" if along.bins != 1 else "")
    fig.colorbar(share, ax=ax, shrink=0.8, label=f"share of the {bins} safe at the track heading")
    _zoom_to_track(ax, track_map, pad=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    profile = kernel.params.to_dict()["profile"]
    ax.set_title(f"{profile} kernel along the track direction: {100 * float(np.mean(along.any_safe)):.0f} % of "
                 f"the track's cells have a safe bin (grey: none)", fontsize=9)
    prof = along.profile(bin_m)
    low = fig.add_subplot(grid_spec[1])
    low.stairs(prof["track_width"], prof["edges"], fill=True, color="0.8", label="track width (cells)")
    low.stairs(prof["safe_width"], prof["edges"], fill=True, color="tab:green", alpha=0.8,
               label="width with a safe bin at the track heading")
    thin = along.thinnest(bin_m)
    low.axvline(thin["s"], color="tab:red", lw=0.8)
    low.set_title(f"thinnest: {thin['safe_width']:.2f} m of {thin['track_width']:.2f} m at s = {thin['s']:.1f} m "
                  f"(x {thin['x']:.1f}, y {thin['y']:.1f})", fontsize=8)
    low.set_xlim(0.0, along.track_length)
    low.set_ylim(bottom=0.0)
    low.set_xlabel("arc length along the centerline [m]")
    low.set_ylabel("width [m]")
    low.legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def plot_speed_paths(track_map, paths: Mapping[str, tuple], path, *, title: str = "") -> Path:
    """Driven paths coloured by the measured speed, one panel per label: ``paths`` maps a label to
    ``(xy [N, 2], speeds [N - 1])`` (the speed after each step, so segment k is drawn at ``speeds[k]``);
    one colour scale for all panels."""
    from matplotlib.collections import LineCollection

    items = [(label, np.asarray(xy, dtype=float), np.asarray(v, dtype=float)) for label, (xy, v) in paths.items()]
    fig = _figure(4.6 * max(len(items), 1) + 1.0, 4.4)
    finite = [v[np.isfinite(v)] for _, _, v in items if v.size]
    top = max([float(v.max()) for v in finite if v.size] + [0.1])
    lines = None
    for k, (label, xy, v) in enumerate(items):
        ax = fig.add_subplot(1, max(len(items), 1), k + 1)
        _draw_map(ax, track_map)
        n = min(len(xy) - 1, v.size)
        if n > 0:
            segments = np.stack([xy[:n], xy[1:n + 1]], axis=1)
            lines = LineCollection(segments, cmap="plasma", linewidths=2.0, zorder=3)
            lines.set_array(v[:n])
            lines.set_clim(0.0, top)
            ax.add_collection(lines)
        mean = float(np.nanmean(v)) if v.size else float("nan")
        ax.set_title(f"{label}\nmean {mean:.2f} m/s", fontsize=8)
        _zoom_to_track(ax, track_map)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    if lines is not None:
        fig.colorbar(lines, ax=fig.axes, shrink=0.8, label="speed [m/s]")
    if title:
        fig.suptitle(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)  # no tight_layout: the shared colour bar spans the panels
    return path


def _bars_over_seeds(ax, rows: Sequence[Mapping], key: str, maps: Sequence[str], methods: Sequence[str]) -> None:
    """Bars at the mean of ``key`` over seeds per map and method, error bars from min to max."""
    x = np.arange(len(maps))
    width = 0.8 / max(len(methods), 1)
    for m_idx, method in enumerate(methods):
        means, lo, hi = [], [], []
        for name in maps:
            vals = [float(r[key]) for r in rows if r["map"] == name and r["method"] == method
                    and r.get(key) is not None and np.isfinite(r[key])]
            mean = float(np.mean(vals)) if vals else np.nan
            means.append(mean)
            lo.append(mean - float(np.min(vals)) if vals else 0.0)
            hi.append(float(np.max(vals)) - mean if vals else 0.0)
        ax.bar(x + (m_idx - (len(methods) - 1) / 2) * width, means, width=width * 0.95, label=method,
               yerr=np.array([lo, hi]), capsize=3, alpha=0.85)
    ax.set_xticks(x)
    ax.set_xticklabels(list(maps))


def plot_lap_time_bars(rows: Sequence[Mapping], path, *, methods: Sequence[str]) -> Path:
    """Lap time and success rate per map and method (``rows``: ``map``, ``method`` and an evaluation's
    ``lap_time_s`` and ``success_rate``), bars at the mean over seeds with min-max error bars."""
    maps = sorted({r["map"] for r in rows})
    fig = _figure(max(7.0, 2.2 * len(maps) + 3.0), 3.6)
    for k, (key, label) in enumerate((("lap_time_s", "lap time [s] (completed test laps)"),
                                      ("success_rate", "test success rate"))):
        ax = fig.add_subplot(1, 2, k + 1)
        _bars_over_seeds(ax, rows, key, maps, methods)
        ax.set_ylabel(label)
        if key == "success_rate":
            ax.set_ylim(0, 1.05)
        ax.legend(fontsize=6)
    return _save(fig, path)


def plot_interventions_over_training(series: Sequence[Mapping], path, *, methods: Sequence[str],
                                     window: int = 200) -> Path:
    """Events per ``window`` training steps, mean over seeds: one panel per map, one line per method
    (``series``: ``map``, ``method`` and ``events``, a per-step 0/1 array — interventions for a
    supervised run, crashes for the baseline)."""
    maps = sorted({s["map"] for s in series})
    fig = _figure(4.2 * len(maps) + 1.0, 3.4)
    for k, name in enumerate(maps):
        ax = fig.add_subplot(1, len(maps), k + 1)
        for method in methods:
            runs = [np.asarray(s["events"], dtype=float) for s in series if s["map"] == name and s["method"] == method]
            if not runs:
                continue
            n = min(len(r) for r in runs)
            if n < window:
                continue
            sums = [window_sums(r[:n], window) for r in runs]
            ax.plot(sums[0][0], np.mean([y for _, y in sums], axis=0), marker="o", ms=2.5, lw=1.2,
                    label=method + (" (crashes)" if method.startswith("baseline") else ""))
        ax.set_xlabel("training step (10 Hz)")
        ax.set_ylabel(f"per {window} steps (mean over seeds)")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=6)
    return _save(fig, path)
