"""`supsafe bench td3`: environment steps per second with one TD3 update per step (batch 100, the
paper's [100, 100] networks), for supsafe's TD3 and stable-baselines3's TD3 on the same environment,
the same number of steps and the same schedule, in the same process, runs interleaved.

Both agents take ``learning_starts`` uniformly random steps, then act with N(0, 0.1) exploration
and do one gradient step per environment step (critic every step, actor every second one). The
environment is ``supsafe/F1Tenth-v0`` when ``import supsafe`` registers it, else gymnasium's
``Pendulum-v1`` (said in ``env_note``). Both run with the same number of torch threads unless
``--sb3-threads`` says otherwise (one by default: with more, OpenMP's spinning threads make SB3
erratic on a loaded two-core machine). Also reported: the environment alone with random actions
(the ceiling for any agent), one update alone at batch 100 and at the car's batch 40, and the
latency of one action by the numpy fast path beside a torch ``inference_mode`` forward of the same
actor (why act() uses numpy).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ..cli.options import add_seed

F1TENTH_ID = "supsafe/F1Tenth-v0"
FALLBACK_ID = "Pendulum-v1"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=_positive, default=2000,
                        help="environment steps per run (default: %(default)s)")
    parser.add_argument("--repeats", type=_positive, default=3,
                        help="runs of each agent; medians reported (default: %(default)s)")
    parser.add_argument("--learning-starts", type=int, default=100,
                        help="random-action steps before updates (default: %(default)s)")
    parser.add_argument("--env", default="auto",
                        help=f"gymnasium id; auto: {F1TENTH_ID} if registered, else {FALLBACK_ID} "
                        "(default: %(default)s)")
    parser.add_argument("--threads", type=_positive, default=1,
                        help="torch threads for supsafe's TD3 (default: %(default)s)")
    parser.add_argument(
        "--sb3-threads", type=_positive, default=None,
        help="torch threads for stable-baselines3 (default: the same as --threads)",
    )
    parser.add_argument("--no-sb3", action="store_true", help="skip the stable-baselines3 runs")
    add_seed(parser, default=0, type=int)


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _make_env(env_id: str):
    """(factory, id, note): the environment to benchmark on."""
    import gymnasium as gym

    import supsafe  # noqa: F401 - registers supsafe's environments when they are built

    note = None
    if env_id == "auto":
        env_id = F1TENTH_ID
        if F1TENTH_ID not in gym.registry:
            env_id, note = FALLBACK_ID, f"{F1TENTH_ID} is not registered in this build; fell back to {FALLBACK_ID}"
    try:  # make, reset and step it once: a registered env that cannot run is reported, not fatal
        probe = gym.make(env_id)
        probe.reset(seed=0)
        probe.step(probe.action_space.sample())
        probe.close()
    except Exception as exc:  # noqa: BLE001 - fall back, and say why
        if env_id == FALLBACK_ID:
            raise
        note = f"{env_id} could not be run ({type(exc).__name__}: {exc}); fell back to {FALLBACK_ID}"
        env_id = FALLBACK_ID
    return (lambda: gym.make(env_id)), env_id, note


def _spaces(env):
    import gymnasium as gym

    obs_space, act_space = env.observation_space, env.action_space
    if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
        raise ValueError(f"bench td3 needs a flat Box observation space, got {obs_space}")
    if not (isinstance(act_space, gym.spaces.Box) and len(act_space.shape) == 1):
        raise ValueError(f"bench td3 needs a flat Box action space, got {act_space}")
    return obs_space.shape[0], act_space.shape[0], act_space.low.astype(np.float64), act_space.high.astype(np.float64)


def _run_supsafe(make_env, args) -> float:
    from supsafe.rl.td3 import TD3, TD3Config, scale_action

    env = make_env()
    obs_dim, act_dim, low, high = _spaces(env)
    identity = bool(np.all(low == -1.0) and np.all(high == 1.0))
    cfg = TD3Config(
        batch_size=100, buffer_size=args.steps, learning_starts=args.learning_starts,
        seed=args.seed, torch_threads=args.threads,
    )
    agent = TD3(obs_dim, act_dim, cfg)
    buf = agent.make_buffer()
    obs, _ = env.reset(seed=args.seed)
    start = time.perf_counter()
    for t in range(args.steps):
        a = agent.random_action() if t < cfg.learning_starts else agent.act(obs, explore=True)
        nxt, reward, terminated, truncated, _ = env.step(a if identity else scale_action(a, low, high))
        buf.add(obs, a, reward, nxt, terminated)
        obs = env.reset()[0] if terminated or truncated else nxt
        if t >= cfg.learning_starts:
            agent.update(buf)
    wall = time.perf_counter() - start
    env.close()
    return args.steps / wall


def _run_sb3(make_env, args) -> float:
    import torch  # here, not at module level: the CLI imports this module to register it
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(args.sb3_threads or args.threads)
    env = make_env()
    _, act_dim, _, _ = _spaces(env)
    model = SB3TD3(
        "MlpPolicy", env, learning_rate=1e-3, buffer_size=args.steps, learning_starts=args.learning_starts,
        batch_size=100, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1,
        action_noise=NormalActionNoise(np.zeros(act_dim), 0.1 * np.ones(act_dim)),  # in [-1, 1] units
        policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5,
        policy_kwargs={"net_arch": [100, 100]}, seed=args.seed, device="cpu", verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - start
    env.close()
    return args.steps / wall


def _env_only(make_env, args) -> float:
    env = make_env()
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    n = min(args.steps, 2000)
    start = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - start
    env.close()
    return n / wall


def _act_latency(obs_dim: int, act_dim: int, threads: int, calls: int) -> tuple[float, float]:
    """Median µs per action: supsafe's numpy path, and a torch inference_mode forward."""
    import torch  # here, not at module level: the CLI imports this module to register it

    from supsafe.rl.td3 import TD3, TD3Config

    agent = TD3(obs_dim, act_dim, TD3Config(torch_threads=threads))
    module = agent.actor_module()
    obs = np.zeros(obs_dim, np.float32)
    x = torch.zeros(1, obs_dim)

    def torch_act(o):
        with torch.inference_mode():
            x.copy_(torch.from_numpy(o))
            return module(x).numpy()[0].copy()

    results = []
    for fn in (agent.act, torch_act):
        samples = []
        for _ in range(5):
            start = time.perf_counter()
            for _ in range(calls):
                fn(obs)
            samples.append((time.perf_counter() - start) / calls * 1e6)
        results.append(round(statistics.median(samples), 1))
    return results[0], results[1]


def _update_latency(obs_dim: int, act_dim: int, threads: int, batch_size: int, updates: int) -> float:
    """Median µs per TD3 update (critic every call, actor every second) on random transitions."""
    from supsafe.rl.td3 import TD3, TD3Config

    agent = TD3(obs_dim, act_dim, TD3Config(batch_size=batch_size, torch_threads=threads))
    buf = agent.make_buffer(4096)
    rng = np.random.default_rng(0)
    n = 4096
    buf.add(rng.normal(size=(n, obs_dim)), rng.uniform(-1, 1, (n, act_dim)), rng.normal(size=n),
            rng.normal(size=(n, obs_dim)), rng.random(n) < 0.05)
    agent.update(buf, 20)
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        agent.update(buf, updates)
        samples.append((time.perf_counter() - start) / updates * 1e6)
    return round(statistics.median(samples), 1)


def run(args: argparse.Namespace) -> dict:
    import torch  # here, not at module level: the CLI imports this module to register it
    make_env, env_id, note = _make_env(args.env)
    probe = make_env()
    obs_dim, act_dim, _, _ = _spaces(probe)
    probe.close()

    sb3_note = None
    if args.no_sb3:
        sb3_note = "skipped (--no-sb3)"
    else:
        try:
            import stable_baselines3  # noqa: F401
        except ImportError:
            sb3_note = "stable-baselines3 is not installed (pip install stable-baselines3); its figures are null"

    ours, theirs = [], []
    for _ in range(args.repeats):  # interleaved, so machine-load drift hits both alike
        ours.append(_run_supsafe(make_env, args))
        if sb3_note is None:
            theirs.append(_run_sb3(make_env, args))
    torch.set_num_threads(args.threads)
    steps_per_s = statistics.median(ours)
    sb3 = statistics.median(theirs) if theirs else None
    act_us, torch_act_us = _act_latency(obs_dim, act_dim, args.threads, min(args.steps, 2000))
    figures = {
        "env": env_id,
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "steps": args.steps,
        "repeats": args.repeats,
        "steps_per_s": round(steps_per_s, 1),
        "sb3_steps_per_s": None if sb3 is None else round(sb3, 1),
        "ratio": None if sb3 is None else round(steps_per_s / sb3, 2),
        "steps_per_s_runs": [round(v, 1) for v in ours],
        "sb3_steps_per_s_runs": [round(v, 1) for v in theirs],
        "env_only_steps_per_s": round(_env_only(make_env, args), 1),
        "update_us": _update_latency(obs_dim, act_dim, args.threads, 100, min(args.steps, 400)),
        "update_us_batch40": _update_latency(obs_dim, act_dim, args.threads, 40, min(args.steps, 400)),
        "act_us": act_us,
        "torch_inference_act_us": torch_act_us,
        "threads": args.threads,
        "sb3_threads": None if sb3 is None else (args.sb3_threads or args.threads),
    }
    if note:
        figures["env_note"] = note
    if sb3_note:
        figures["sb3_note"] = sb3_note
    return figures
