"""`supsafe demo`: the whole method on the shipped lab map with no other input.

1. build the viability kernel of the map (or reuse the cached one);
2. train a randomly initialised TD3 agent with the supervisor (the paper's reformulation: the car
   never crashes), one TD3 update every 4 steps as in the study, and select the agent: 12 times in
   the run the online and the target actor drive 20 validation laps of a quarter track with the
   supervisor on, and the one with the most laps driven without an intervention is kept (such a lap
   is exactly the lap the agent drives alone);
3. test the selected agent with the supervisor removed;
4. write a report (markdown and figures) and print where it is.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import SupsafeError
from ..output_dir import prepare_output_dir
from ..rl.train_config import DEFAULT_SELECT_ROUNDS, SUPERVISED_UPDATE_EVERY, TrainConfig, speed_kernel_params
from ..studies.speed import SpeedStudyConfig
from ..track.maps import DEFAULT_MAP
from . import format as fmt
from .options import (
    TRAINED_MODES_DEFAULT,
    add_despeckle,
    add_extract_centerline,
    add_force,
    add_json,
    add_kernel_options,
    add_map,
    add_modes,
    add_out,
    add_seed,
    add_speed_options,
    add_steps,
    despeckle_option,
    extract_centerline_if_asked,
    kernel_max_speed,
    load_kernel_option,
    modes_option,
    refuse_modes_with_kernel_file,
    speed_options,
)
from .options import int_option as _int

DEFAULT_OUT = "supsafe-demo"
DEFAULT_STEPS = 4000
DEFAULT_LAPS = 10

#: what a demo writes into its folder (all that --force may replace)
_DEMO_FILES = ("run", "figures", "report.md")

# The help's description: the module docstring's steps, as one paragraph argparse can wrap.
_DESCRIPTION = (
    "The whole method on the shipped lab map with no other input: (1) build the map's viability kernel "
    "(or reuse the cached one); (2) train a randomly initialised TD3 agent with the supervisor, the paper's "
    f"reformulation, so the car never crashes (one TD3 update every {SUPERVISED_UPDATE_EVERY} steps, as in the "
    f"study), and select the agent: {DEFAULT_SELECT_ROUNDS} times in the run the online and the target actor drive "
    f"{TrainConfig.select_laps} validation laps of {fmt.percent(TrainConfig.select_lap_fraction, 0)} of the track "
    "with the supervisor on, and the one with the most laps without an intervention is kept; (3) test the selected "
    "agent with the supervisor removed; (4) write a report (markdown and figures) into DIR and print where it is."
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="train an agent with the supervisor on the lab map, test it, write a report",
        description=_DESCRIPTION,
    )
    add_out(p, "output directory", required=False, default=DEFAULT_OUT)
    add_map(p, default_text=f"{DEFAULT_MAP}, the lab map")
    add_extract_centerline(p)
    add_despeckle(p)
    add_steps(p, "training steps", default=str(DEFAULT_STEPS))
    p.add_argument("--laps", default=str(DEFAULT_LAPS), metavar="N", help="test laps (default: %(default)s)")
    add_seed(p)
    add_kernel_options(p, profile_default=None, profile_default_text="robust; with --kernel: the file's")
    add_speed_options(p, default_text="the paper's constant 2 m/s; with a --kernel of speed modes: its top speed")
    add_modes(p, default_text=TRAINED_MODES_DEFAULT)
    add_force(p)
    add_json(p)
    p.set_defaults(func=_demo)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _demo(args: argparse.Namespace) -> int:
    extract_centerline_if_asked(args, args.map or DEFAULT_MAP)
    max_speed, speeds, mu = speed_options(args)
    result = run_demo(
        out=args.out, map_name=args.map, steps=_int("steps", args.steps), laps=_int("laps", args.laps),
        seed=_int("seed", args.seed, minimum=0), kernel_profile=args.kernel_profile, kernel=args.kernel,
        force=args.force, progress=sys.stderr.isatty(), say=_say, despeckle=despeckle_option(args),
        max_speed=max_speed, speeds=speeds, mu=mu, modes=modes_option(args),
    )
    if args.json:
        print(json.dumps(result))
    else:
        print(f"report: {result['report']}")
    return 0


def _speed_reward(max_speed) -> dict:
    """An agent choosing its speed is trained with the speed study's reward (the paper's -1 at an
    intervention and nothing else makes standing still optimal); at constant speed, the paper's."""
    if max_speed is None:
        return {}
    return {"progress_reward": SpeedStudyConfig.progress_reward,
            "progress_reward_unit": SpeedStudyConfig.progress_reward_unit, "step_cost": SpeedStudyConfig.step_cost}


def run_demo(out=DEFAULT_OUT, map_name=None, steps=DEFAULT_STEPS, laps=DEFAULT_LAPS, seed=0,
             kernel_profile=None, kernel=None, force=False, progress=False, say=_say, despeckle=None,
             max_speed=None, speeds=None, mu=None, modes=None) -> dict:
    """Run the demo into ``out``; returns a dict of its figures (``report`` is the markdown path).
    ``kernel_profile`` None means robust; ``kernel``, a kernel file built for the map, replaces the
    cached kernel (its profile must agree with ``kernel_profile`` when both are given). ``despeckle``
    is load_map's. ``max_speed`` (with ``speeds``, ``mu``): the agent chooses its speed up to it, over a
    kernel of speed modes (:func:`~supsafe.rl.train_config.speed_kernel_params`), trained with the speed
    study's reward (:class:`~supsafe.studies.speed.SpeedStudyConfig`); a ``kernel`` file of speed modes
    gives it. ``modes``: the kernel's steering levels (per speed with ``max_speed``; None: the
    profile's, for robust at constant speed the ones chosen for the map; not with ``kernel``, which holds its own)."""
    from ..rl.evaluation import EvalConfig, evaluate_agent, save_laps
    from ..rl.training import make_training_env, make_validator, read_log, select_every, train
    from ..safety.along_track import kernel_along_track
    from ..safety.kernel import kernel_params
    from ..safety.kernel_cache import get_kernel
    from ..safety.supervisor import make_supervisor
    from ..studies.intervention_places import intervention_places
    from ..studies.plots import (
        plot_interventions,
        plot_kernel_along_track,
        plot_steering,
        plot_training_rewards,
        plot_trajectories,
    )
    from ..track.maps import load_map

    started = time.perf_counter()
    # Inputs first, then the output folder, then the work: bad input fails before anything is written.
    if max_speed is not None and (kernel_profile or "robust") != "robust":
        raise SupsafeError("--max-speed needs the robust kernel profile (the paper profile has no speed modes)")
    refuse_modes_with_kernel_file(kernel, modes)
    params = (kernel_params(kernel_profile or "robust", modes=modes) if max_speed is None
              else speed_kernel_params(max_speed, speeds, mu, modes=modes))
    track_map = load_map(map_name or DEFAULT_MAP, despeckle=despeckle, require_centerline=True)
    if kernel is not None:
        kernel_file = kernel
        kernel = load_kernel_option(kernel_file, track_map, kernel_profile)
        kinfo = {"path": Path(kernel_file), "cached": False, "build_s": 0.0, "given": True}
        max_speed = kernel_max_speed(kernel_file, kernel, max_speed)
        if max_speed is not None:
            speeds, mu = int(kernel.params.speeds), float(kernel.params.vehicle.mu)
    out = prepare_output_dir(out, _DEMO_FILES, force=force, kind="demo",
                             exists_hint="use --force to replace it, or --out DIR")
    run_dir = out / "run"
    centerline = track_map.centerline
    assert centerline is not None  # require_centerline: load_map raised otherwise
    say(f"map {track_map.name}: {centerline.length:.1f} m loop")

    if kernel is None:
        # The robust default is chosen per map (kernel_choice; lab65 keeps 9 modes at 2 m/s).
        chosen = params.to_dict()["profile"] == "robust" and max_speed is None and modes is None
        kernel, kinfo = get_kernel(track_map, None if chosen else params)
    kernel_profile = kernel.params.to_dict()["profile"]
    stats = kernel.stats
    say(f"viability kernel ({kernel_profile}): {_kernel_origin(kinfo)}, {fmt.percent(stats['safe_fraction'])} of "
        f"drivable states safe ({kinfo['path']})")
    supervisor = make_supervisor(track_map, kernel)

    config = TrainConfig(map=str(track_map.yaml_path), despeckle=track_map.despeckle, method="supervisor",
                         steps=steps, seed=seed,
                         out_dir=str(run_dir), kernel_profile=kernel_profile, eval_laps=laps,
                         progress=progress, tensorboard=False,
                         select_every=select_every(steps, DEFAULT_SELECT_ROUNDS),
                         update_every=SUPERVISED_UPDATE_EVERY, max_speed=max_speed, speeds=speeds, mu=mu,
                         kernel_modes=modes, **_speed_reward(max_speed))
    say(f"training a random TD3 agent with the supervisor for {fmt.count(steps, 'step')} "
        f"({steps / 10:.0f} s of driving)")
    env, _ = make_training_env(config, track_map=track_map, supervisor=supervisor)
    summary = train(config, env=env, validator=make_validator(config, track_map, kernel))
    agent = summary.pop("agent")
    summary.pop("last_agent")
    sel = summary["selection"]
    say(
        f"trained in {fmt.seconds(summary['wall_s'])}: {fmt.count(summary['training_crashes'], 'crash')}, "
        f"{fmt.count(summary['interventions'], 'intervention')}, {fmt.count(summary['laps'], 'lap')} driven"
        + ("" if sel["step"] is None else
           f"; selected the {sel['actor']} actor of step {sel['step']} ({sel['score']['clean_laps']}/"
           f"{sel['score']['laps']} validation laps without an intervention)")
    )

    say(f"testing with the supervisor removed: {fmt.count(laps, 'lap')}")
    metrics, lap_results = evaluate_agent(agent, track_map, EvalConfig(laps=laps), max_speed=max_speed,
                                          speed=config.speed)
    (run_dir / "eval.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    save_laps(run_dir / "eval_laps.npz", lap_results)
    say(f"test laps: success {fmt.percent(metrics['success_rate'], 0)}, lap time {fmt.seconds(metrics['lap_time_s'])}"
        + ("" if metrics["mean_speed_m_s"] is None else
           f", speed mean {metrics['mean_speed_m_s']:.2f} / max {metrics['max_speed_m_s']:.2f} m/s"))

    log = read_log(run_dir)
    fig_dir = out / "figures"
    figures = {
        "training_rewards": plot_training_rewards(
            [{"map": track_map.name, "method": "supervisor", "seed": seed, "reward": log["reward"]}],
            fig_dir / "training_rewards.png"),
        "steering": plot_steering(log, fig_dir / "steering.png"),
        "trajectories": plot_trajectories(
            track_map, {"supervisor": [lap.path for lap in lap_results]}, fig_dir / "trajectories.png",
            crashes={"supervisor": [lap.path[-1] for lap in lap_results if lap.crashed]}),
    }
    # Where on the track: the interventions over the map, and the kernel at the track's direction.
    places = intervention_places([log], centerline)
    along = kernel_along_track(kernel, track_map)
    figures["interventions"] = plot_interventions(track_map, [log], fig_dir / "interventions.png")
    figures["kernel_along_track"] = plot_kernel_along_track(kernel, track_map, fig_dir / "kernel_along_track.png",
                                                            along=along)
    wall = time.perf_counter() - started
    report = _write_report(out / "report.md", track_map, kernel_profile, kinfo, stats, summary, metrics, log,
                           figures, wall, places=places, along=along,
                           speed_text="constant 2 m/s" if max_speed is None else
                           f"speed chosen by the agent in [0, {max_speed:g}] m/s",
                           reward_text=_reward_text(config))
    return {
        "report": str(report),
        "map": track_map.name,
        "steps": summary["steps"],
        "training_crashes": summary["training_crashes"],
        "interventions": summary["interventions"],
        "success_rate": metrics["success_rate"],
        "lap_time_s": metrics["lap_time_s"],
        "max_speed": max_speed,
        "mean_speed_m_s": metrics["mean_speed_m_s"],
        "max_speed_m_s": metrics["max_speed_m_s"],
        "crashes": metrics["crashes"],
        "wall_s": wall,
    }


def _kernel_origin(kinfo: dict) -> str:
    if kinfo.get("given"):
        return f"loaded from {kinfo['path']} (--kernel)"
    return "reused from cache" if kinfo["cached"] else f"built in {fmt.seconds(kinfo['build_s'])}"


def _selection_line(sel) -> str:
    if not sel or sel["step"] is None:
        return "- agent: the one trained last"
    sc = sel["score"]
    return (f"- agent: selected over {sel['rounds']} validation rounds (supervisor on, {sel['laps']} laps per "
            f"candidate, {sel['wall_s']:.1f} s in all): the {sel['actor']} actor of step {sel['step']}, "
            f"{sc['clean_laps']}/{sc['laps']} laps without an intervention, {sc['interventions_per_lap']:.1f} "
            "interventions per lap")


def _kernel_along_track_line(along) -> str:
    """The report's line on the kernel at the track direction: how much of the track, thinnest where."""
    thin = along.thinnest()
    return (f"- at the track direction: {fmt.percent(float(along.any_safe.mean()), 0)} of the track's cells have a "
            f"safe steering bin, {fmt.percent(float(along.fraction.mean()), 0)} of the bins on average; thinnest "
            f"at s = {thin['s']:.1f} m (x {thin['x']:.1f}, y {thin['y']:.1f}): {thin['safe_width']:.2f} m of "
            f"{thin['track_width']:.2f} m wide with a safe bin")


def _intervention_places_line(places) -> str:
    """The report's line on where along the track and when in training the interventions were."""
    n_early = int(places.early.sum())
    busiest = places.busiest()
    return (f"- interventions on the track: {n_early} in the first half of training, {places.count - n_early} in "
            "the second" + ("" if busiest is None else
                            f"; most ({busiest['count']}) in the metre around s = {busiest['s']:.1f} m "
                            f"(x {busiest['x']:.1f}, y {busiest['y']:.1f})"))


def _reward_text(config: TrainConfig) -> str:
    """What the report says the agent was rewarded for."""
    if not config.progress_reward and not config.step_cost:
        return "its only reward was -1 whenever the supervisor had to intervene"
    per = "metre along the centerline" if config.progress_reward_unit == "metre" else "lap"
    return (f"its reward was -1 whenever the supervisor had to intervene, else {config.progress_reward:g} per {per} "
            f"driven minus {config.step_cost:g} a step (the speed study's reward: the paper's alone makes standing "
            "still optimal for an agent that chooses its speed)")


def _write_report(path: Path, track_map, profile, kinfo, kstats, summary, metrics, log, figures, wall, *,
                  places=None, along=None, speed_text: str = "constant 2 m/s",
                  reward_text: str = "its only reward was -1 whenever the supervisor had to intervene") -> Path:
    n = len(log["reward"])
    chunks = []
    for a in range(0, n, 1000):
        b = min(a + 1000, n)
        chunks.append((a, b, int(log["intervened"][a:b].sum())))
    lines = [
        "# supsafe demo: online training with a safety supervisor",
        "",
        f"Map `{track_map.name}` ({track_map.centerline.length:.1f} m loop), {speed_text}, 10 Hz. A randomly "
        f"initialised TD3 agent learned to drive with the supervisor checking every action; {reward_text}. "
        f"It was then tested with the supervisor removed. "
        f"Total wall time {wall:.0f} s.",
        "",
        "## Kernel",
        "",
        f"- profile `{profile}`, {_kernel_origin(kinfo)}",
        f"- safe states: {kstats['safe_states']:,} of {kstats['drivable_states']:,} drivable "
        f"({fmt.percent(kstats['safe_fraction'])})",
        *([] if along is None else [_kernel_along_track_line(along)]),
        "",
        "## Training (supervisor on)",
        "",
        f"- steps: {summary['steps']} ({summary['steps'] / 10:.0f} s of driving), wall {summary['wall_s']:.1f} s",
        f"- **crashes: {summary['training_crashes']}**",
        f"- interventions: {summary['interventions']} (no safe action: {summary['no_safe_action']})",
        f"- laps driven: {summary['laps']}",
        _selection_line(summary["selection"]),
        *([] if places is None else [_intervention_places_line(places)]),
        "",
        "| steps | interventions | intervention reward per 20 steps |",
        "|---|---|---|",
    ]
    for a, b, k in chunks:
        lines.append(f"| {a}–{b} | {k} | {-20.0 * k / max(b - a, 1):.3f} |")
    nlt = metrics.get("normalised_lap_time")
    lines += [
        "",
        "## Test laps (supervisor removed)",
        "",
        "| metric | value |",
        "|---|---|",
        f"| laps | {metrics['laps']} |",
        f"| success rate | {fmt.percent(metrics['success_rate'], 0)} |",
        f"| lap time | {fmt.seconds(metrics['lap_time_s'])} |",
        *([f"| normalised lap time | {nlt:.3f} |"] if nlt is not None else []),
        f"| distance | {metrics['distance_m']:.1f} m |",
        f"| mean abs steering | {metrics['mean_abs_steering']:.3f} rad |",
        f"| total curvature | {metrics['total_curvature']:.1f} 1/m |",
        f"| crashes | {metrics['crashes']} |",
        f"| timeouts | {metrics['timeouts']} |",
        *([] if metrics.get("mean_speed_m_s") is None else
          [f"| speed mean / max | {metrics['mean_speed_m_s']:.2f} / {metrics['max_speed_m_s']:.2f} m/s |"]),
        "",
        "## Figures",
        "",
    ]
    for key, fig in figures.items():
        lines += [f"![{key}]({Path(fig).relative_to(path.parent).as_posix()})", ""]
    lines += [f"Run directory (config, per-step log, agent): `{Path('run')}`", ""]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
