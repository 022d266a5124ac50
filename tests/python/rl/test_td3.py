"""TD3: parity of the fused, hand-differentiated update with a plain autograd TD3, learning a toy
task, reproducibility, checkpoints and resume, bootstrapping, the fast act path, bad input."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from supsafe.errors import SupsafeError
from supsafe.rl.checkpoint import load_checkpoint, save_checkpoint
from supsafe.rl.replay_buffer import Batch
from supsafe.rl.td3 import TD3, TD3Config, scale_action, td_target, unscale_action

OBS, ACT = 5, 2


def _filled_buffer(agent: TD3, n: int = 300, seed: int = 0):
    rng = np.random.default_rng(seed)
    buf = agent.make_buffer(1000)
    buf.add(
        rng.normal(size=(n, agent.obs_dim)),
        rng.uniform(-1, 1, (n, agent.act_dim)),
        rng.normal(size=n),
        rng.normal(size=(n, agent.obs_dim)),
        rng.random(n) < 0.2,
    )
    return buf


def _random_batch(n: int, seed: int, terminated=None) -> Batch:
    rng = np.random.default_rng(seed)
    term = (rng.random((n, 1)) < 0.3) if terminated is None else np.full((n, 1), terminated)
    return Batch(
        rng.normal(size=(n, OBS)).astype(np.float32),
        rng.uniform(-1, 1, (n, ACT)).astype(np.float32),
        rng.normal(size=(n, 1)).astype(np.float32),
        rng.normal(size=(n, OBS)).astype(np.float32),
        term.astype(np.float32),
    )


# ------------------------------------------------------------------ plain reference implementation


def _linear_stack(layers, index=None, out_act=None):
    """nn.Sequential from (W [in, out], b [out]) pairs; ``index`` picks one of the twin critics."""
    mods = []
    for layer, (W, b) in enumerate(layers):
        W = W[index] if index is not None else W
        b = b[index].reshape(-1) if index is not None else b
        lin = torch.nn.Linear(W.shape[0], W.shape[1])
        with torch.no_grad():
            lin.weight.copy_(W.t())
            lin.bias.copy_(b)
        mods.append(lin)
        mods.append(torch.nn.ReLU() if layer < len(layers) - 1 else (out_act or torch.nn.Identity()))
    return torch.nn.Sequential(*mods)


def _flat(modules):
    """Flatten nn.Linear parameters into the agent's layout (W transposed, critics interleaved)."""
    if len(modules) == 1:
        out = []
        for m in modules[0]:
            if isinstance(m, torch.nn.Linear):
                out += [m.weight.detach().t().reshape(-1), m.bias.detach().reshape(-1)]
        return torch.cat(out)
    q1, q2 = [[m for m in q if isinstance(m, torch.nn.Linear)] for q in modules]
    out = []
    for a, b in zip(q1, q2):
        out += [torch.stack([a.weight.detach().t(), b.weight.detach().t()]).reshape(-1)]
        out += [torch.stack([a.bias.detach(), b.bias.detach()]).reshape(-1)]
    return torch.cat(out)


def _flat_grad(modules):
    if len(modules) == 1:
        out = []
        for m in modules[0]:
            if isinstance(m, torch.nn.Linear):
                out += [m.weight.grad.t().reshape(-1), m.bias.grad.reshape(-1)]
        return torch.cat(out)
    q1, q2 = [[m for m in q if isinstance(m, torch.nn.Linear)] for q in modules]
    out = []
    for a, b in zip(q1, q2):
        out += [torch.stack([a.weight.grad.t(), b.weight.grad.t()]).reshape(-1)]
        out += [torch.stack([a.bias.grad, b.bias.grad]).reshape(-1)]
    return torch.cat(out)


class ReferenceTD3:
    """Textbook TD3 (two separate critics, autograd, torch.optim.Adam) started from an agent's
    weights and RNG state, to check the fast implementation against."""

    def __init__(self, agent: TD3):
        cfg = agent.config
        self.cfg, self.agent = cfg, agent
        self.actor = _linear_stack(agent.actor.layers, out_act=torch.nn.Tanh())
        self.q = [_linear_stack(agent.critic.layers, index=i) for i in range(2)]
        self.actor_t = copy.deepcopy(self.actor)
        self.q_t = [copy.deepcopy(q) for q in self.q]
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, foreach=False)
        self.critic_opt = torch.optim.Adam(
            [p for q in self.q for p in q.parameters()], lr=cfg.critic_lr, foreach=False
        )
        self.gen = torch.Generator()
        self.gen.set_state(agent._torch_gen.get_state())
        self.updates = 0

    def update(self, batch: Batch):
        cfg = self.cfg
        obs, act, rew, nobs, term = (torch.as_tensor(np.asarray(x, np.float32)) for x in batch)
        with torch.no_grad():
            noise = torch.randn(act.shape, generator=self.gen)
            noise = (noise * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
            na = (self.actor_t(nobs) + noise).clamp(-1, 1)
            x = torch.cat([nobs, na], 1)
            nq = torch.min(self.q_t[0](x), self.q_t[1](x))
            y = rew + cfg.gamma * (1 - term) * nq
        x = torch.cat([obs, act], 1)
        loss = torch.nn.functional.mse_loss(self.q[0](x), y) + torch.nn.functional.mse_loss(self.q[1](x), y)
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_grad = _flat_grad(self.q)
        self.critic_opt.step()
        self.updates += 1
        if self.updates % cfg.policy_delay == 0:
            for p in self.q[0].parameters():
                p.requires_grad_(False)
            actor_loss = -self.q[0](torch.cat([obs, self.actor(obs)], 1)).mean()
            self.actor_opt.zero_grad()
            actor_loss.backward()
            for p in self.q[0].parameters():
                p.requires_grad_(True)
            self.actor_grad = _flat_grad([self.actor])
            self.actor_opt.step()
            with torch.no_grad():
                for net, tgt in [(self.actor, self.actor_t), (self.q[0], self.q_t[0]), (self.q[1], self.q_t[1])]:
                    for p, pt in zip(net.parameters(), tgt.parameters()):
                        pt.mul_(1 - cfg.tau).add_(cfg.tau * p)
        return loss.item()


def _close(a, b, tol=2e-5):
    scale = max(1.0, float(b.abs().max()))
    assert float((a - b).abs().max()) <= tol * scale, float((a - b).abs().max())


def test_fused_critics_equal_two_separate_networks():
    agent = TD3(OBS, ACT, TD3Config(seed=3))
    batch = _random_batch(64, 0)
    q = agent.q_values(batch.obs, batch.action)
    x = torch.as_tensor(np.concatenate([batch.obs, batch.action], 1))
    for i in range(2):
        ref = _linear_stack(agent.critic.layers, index=i)(x).detach().numpy()[:, 0]
        np.testing.assert_allclose(q[i], ref, rtol=1e-5, atol=1e-6)
    assert not np.allclose(q[0], q[1])  # two independently initialised critics


@pytest.mark.parametrize("fused_adam", [True, False])
def test_update_matches_autograd_td3_step_by_step(fused_adam):
    agent = TD3(OBS, ACT, TD3Config(seed=1, batch_size=32))
    if fused_adam and not agent.critic_opt.use_fused:
        pytest.skip("this torch has no fused Adam kernel")
    agent.actor_opt.use_fused = agent.critic_opt.use_fused = fused_adam
    ref = ReferenceTD3(agent)
    for step in range(6):
        batch = _random_batch(32, 100 + step)
        info = agent.update(batch)
        ref_loss = ref.update(batch)
        assert info["critic_loss"] == pytest.approx(ref_loss, rel=1e-5)
        _close(agent.critic.grad, ref.critic_grad, 1e-5)  # hand-written gradient == autograd
        _close(agent.critic.data, _flat(ref.q))
        _close(agent.critic_target, _flat(ref.q_t))
        if (step + 1) % 2 == 0:
            _close(agent.actor.grad, ref.actor_grad, 1e-5)
        _close(agent.actor.data, _flat([ref.actor]))
        _close(agent.actor_target, _flat([ref.actor_t]))
    assert agent.updates == 6 and agent.actor_opt.step_count == 3
    assert not torch.equal(agent.actor_target, agent.actor.data)


def test_td_target_bootstraps_only_non_terminal():
    r = torch.tensor([[1.0], [1.0], [-1.0]])
    term = torch.tensor([[0.0], [1.0], [1.0]])
    next_q = torch.tensor([[10.0], [10.0], [10.0]])
    y = td_target(r, term, next_q, 0.9)
    np.testing.assert_allclose(y.numpy()[:, 0], [10.0, 1.0, -1.0])


def test_terminal_batch_regresses_on_the_reward_alone():
    # With every transition terminal, the critic loss must be sum_i mean (Q_i(s, a) - r)^2,
    # whatever the target networks say; non-terminal (e.g. truncated) transitions must differ.
    agent = TD3(OBS, ACT, TD3Config(seed=5))
    batch = _random_batch(50, 1, terminated=1.0)
    q = agent.q_values(batch.obs, batch.action)
    expected = ((q - batch.reward[:, 0]) ** 2).mean(axis=1).sum()
    assert agent.update(batch)["critic_loss"] == pytest.approx(expected, rel=1e-5)
    agent = TD3(OBS, ACT, TD3Config(seed=5, gamma=0.99))
    truncated = _random_batch(50, 1, terminated=0.0)
    assert agent.update(truncated)["critic_loss"] != pytest.approx(expected, rel=1e-3)


def test_update_treats_denormals_as_zero_and_restores_the_mode():
    from supsafe.rl.td3 import _flushing_denormals

    batch = _random_batch(32, 3)
    batch.obs[:, 0] = 0.0  # the first-layer weights of input 0 get an exactly zero gradient
    moments = {}
    for flush in (True, False):
        agent = TD3(OBS, ACT, TD3Config(seed=0, flush_denormal=flush))
        agent.critic_opt.exp_avg.fill_(1e-40)  # a denormal first moment, as a dead unit's decays to
        agent.update(batch)
        W1 = agent.critic_opt.exp_avg[: 2 * (OBS + ACT) * 100].view(2, OBS + ACT, 100)
        moments[flush] = W1[:, 0, :]
        assert not _flushing_denormals()  # the caller's mode is back
    assert torch.count_nonzero(moments[True]) == 0  # 0.9 * (denormal -> 0) + 0.1 * 0
    assert torch.count_nonzero(moments[False]) == moments[False].numel()  # 0.9e-40 survives
    torch.set_flush_denormal(True)  # a caller that flushes already keeps doing so
    try:
        TD3(OBS, ACT).update(batch)
        assert _flushing_denormals()
    finally:
        torch.set_flush_denormal(False)


def _params(agent: TD3):
    return [agent.actor.data, agent.critic.data, agent.actor_target, agent.critic_target,
            agent.actor_opt.exp_avg_sq, agent.critic_opt.exp_avg]


def test_same_seed_gives_bitwise_identical_parameters():
    runs = []
    for seed in (11, 11, 12):
        agent = TD3(OBS, ACT, TD3Config(seed=seed, batch_size=40))
        buf = _filled_buffer(agent)
        agent.update(buf, 40)
        runs.append(_params(agent))
    assert all(torch.equal(a, b) for a, b in zip(runs[0], runs[1]))
    assert not torch.equal(runs[0][0], runs[2][0])


def test_checkpoint_resume_continues_bit_identically(tmp_path):
    def play(agent, buf, rng, steps):
        """A few env-like steps: act with exploration, store, update."""
        actions = []
        for _ in range(steps):
            obs = rng.normal(size=OBS).astype(np.float32)
            a = agent.act(obs, explore=True)
            buf.add(obs, a, float(rng.normal()), rng.normal(size=OBS), bool(rng.random() < 0.1))
            agent.update(buf)
            actions.append(a)
        return np.array(actions)

    agent = TD3(OBS, ACT, TD3Config(seed=2, batch_size=20))
    buf = _filled_buffer(agent, n=50)
    rng = np.random.default_rng(0)
    play(agent, buf, rng, 15)  # an odd count: the resumed run is mid policy-delay cycle
    path = agent.save(tmp_path / "ckpt.pt", buffer=buf, extra={"env_steps": 65, "rng": rng.bit_generator.state})

    expected_actions = play(agent, buf, rng, 20)
    ck = load_checkpoint(path, obs_dim=OBS, act_dim=ACT)
    assert ck.extra["env_steps"] == 65
    rng2 = np.random.default_rng()
    rng2.bit_generator.state = ck.extra["rng"]
    resumed_actions = play(ck.agent, ck.buffer, rng2, 20)
    np.testing.assert_array_equal(resumed_actions, expected_actions)
    assert all(torch.equal(a, b) for a, b in zip(_params(ck.agent), _params(agent)))
    assert ck.agent.updates == agent.updates
    np.testing.assert_array_equal(ck.buffer.transitions().obs, buf.transitions().obs)


def test_checkpoint_of_another_observation_size_is_refused(tmp_path):
    path = TD3(OBS, ACT).save(tmp_path / "ckpt.pt")
    with pytest.raises(SupsafeError, match=f"observations of size {OBS}.*environment has 7"):
        load_checkpoint(path, obs_dim=7)
    with pytest.raises(SupsafeError, match="actions of size"):
        TD3.load(path, act_dim=1)
    other = TD3(7, ACT, TD3Config(seed=9))
    before = other.actor.data.clone()
    with pytest.raises(SupsafeError, match=f"observations of size {OBS}"):
        other.load_state_dict(torch.load(path, weights_only=True)["agent"])
    assert torch.equal(other.actor.data, before)  # nothing lost
    assert TD3.load(path, obs_dim=OBS, torch_threads=1).obs_dim == OBS
    with pytest.raises(SupsafeError, match="can be overridden"):
        load_checkpoint(path, gamma=0.5)
    wide = TD3(OBS, ACT, TD3Config(hidden_sizes=(64, 64)))
    with pytest.raises(SupsafeError, match="hidden layers"):
        wide.load_state_dict(TD3(OBS, ACT).state_dict())


def test_checkpoint_bad_files(tmp_path):
    with pytest.raises(SupsafeError, match="no file"):
        load_checkpoint(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"garbage")
    with pytest.raises(SupsafeError, match="not a readable"):
        load_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(SupsafeError, match="not a supsafe checkpoint"):
        load_checkpoint(other)
    agent = TD3(OBS, ACT)
    with pytest.raises(SupsafeError, match="buffer sizes"):
        save_checkpoint(tmp_path / "x.pt", agent, buffer=TD3(OBS + 1, ACT).make_buffer(10))
    assert not (tmp_path / "x.pt").exists()


def test_fast_act_equals_the_torch_actor():
    agent = TD3(OBS, ACT, TD3Config(seed=4))
    agent.update(_filled_buffer(agent), 4)  # act must follow actor updates
    module = agent.actor_module()
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(16, OBS)).astype(np.float32)
    ref = module(torch.from_numpy(obs)).detach().numpy()
    np.testing.assert_allclose(agent.act(obs), ref, rtol=1e-5, atol=1e-6)
    single = agent.act(obs[3])
    assert single.shape == (ACT,) and single.dtype == np.float32
    np.testing.assert_allclose(single, ref[3], rtol=1e-5, atol=1e-6)
    kept = agent.act(obs[0])
    agent.act(obs[1])
    np.testing.assert_allclose(kept, ref[0], rtol=1e-5, atol=1e-6)  # no shared output buffer
    noisy = agent.act(np.repeat(obs[:1], 500, 0), explore=True)
    assert np.all(np.abs(noisy) <= 1.0)
    assert 0.05 < float(np.std(noisy[:, 0])) < 0.15  # N(0, 0.1), a little clipping
    quiet = agent.act(np.repeat(obs[:1], 500, 0), explore=True, noise=0.01)  # a schedule's value
    assert 0.005 < float(np.std(quiet[:, 0])) < 0.015
    np.testing.assert_array_equal(agent.act(obs, explore=True, noise=0.0), agent.act(obs))
    with pytest.raises(SupsafeError, match="noise must be a non-negative finite number"):
        agent.act(obs, explore=True, noise=-1.0)


def test_with_actor_deploys_the_target_actor_as_a_standalone_copy():
    agent = TD3(OBS, ACT, TD3Config(seed=5))
    agent.update(_filled_buffer(agent), 40)
    online, target = agent.actor_params("online"), agent.actor_params("target")
    assert not online.equal(target)  # the Polyak average lags the actor
    deployed = agent.with_actor("target")
    assert deployed.state_dict()["actor"].equal(target)
    assert deployed.state_dict()["critic"].equal(agent.state_dict()["critic"])
    obs = np.random.default_rng(2).normal(size=(8, OBS)).astype(np.float32)
    assert not np.allclose(deployed.act(obs), agent.act(obs))
    twin = agent.with_actor(online)
    np.testing.assert_array_equal(twin.act(obs), agent.act(obs))
    online.zero_()  # a copy: changing it changes neither agent
    np.testing.assert_array_equal(twin.act(obs), agent.act(obs))
    agent.update(_filled_buffer(agent, seed=1), 4)
    assert deployed.state_dict()["actor"].equal(target)  # training the original leaves the copy alone
    with pytest.raises(SupsafeError, match="unknown actor 'best'"):
        agent.actor_params("best")
    with pytest.raises(SupsafeError, match="actor parameters have shape"):
        agent.with_actor(torch.zeros(3))


def test_act_and_update_reject_bad_input():
    agent = TD3(OBS, ACT)
    with pytest.raises(SupsafeError, match="shape"):
        agent.act(np.zeros(OBS + 1))
    with pytest.raises(SupsafeError, match="NaN"):
        agent.act(np.full(OBS, np.nan))
    with pytest.raises(SupsafeError, match="empty"):
        agent.update(agent.make_buffer(10))
    with pytest.raises(SupsafeError, match="positive integer"):
        agent.update(_filled_buffer(agent), 0)
    with pytest.raises(SupsafeError, match="agent expects"):
        agent.update(_filled_buffer(TD3(OBS + 1, ACT)))
    bad = _random_batch(8, 0)
    with pytest.raises(SupsafeError, match="batch.obs"):
        agent.update(Batch(bad.obs[:, :2], *list(bad)[1:]))


@pytest.mark.parametrize(
    "field, value",
    [
        ("tau", 0.0), ("gamma", 1.5), ("actor_lr", -1e-3), ("critic_lr", float("nan")),
        ("policy_delay", 0), ("batch_size", 2.5), ("hidden_sizes", ()), ("hidden_sizes", (100, 0)),
        ("policy_noise", -0.1), ("learning_starts", -1), ("seed", -3), ("torch_threads", 0),
        ("device", "no-such-device"), ("adam_betas", (0.9, 1.0)), ("flush_denormal", 1),
    ],
)
def test_config_validation_names_the_field(field, value):
    with pytest.raises(SupsafeError, match=f"TD3Config.{field}"):
        TD3(OBS, ACT, TD3Config(**{field: value}))


def test_config_round_trip_and_car_profile():
    cfg = TD3Config.car(seed=4)
    assert cfg.batch_size == 40 and cfg.seed == 4
    assert TD3Config.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(SupsafeError, match="unknown fields"):
        TD3Config.from_dict({"batch": 3})


def test_action_scaling_round_trip():
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 4.0])
    a = np.array([[-1.0, 1.0], [0.0, 0.5]])
    np.testing.assert_allclose(scale_action(a, low, high), [[-2.0, 4.0], [0.0, 3.0]])
    np.testing.assert_allclose(unscale_action(scale_action(a, low, high), low, high), a)


class _MoveToTarget:
    """1-D point mass: x' = x + 0.25 a; reward -|x' - g|; obs [x - g, g]; 10-step episodes that
    end by truncation. Optimal return ≈ -0.85, random ≈ -6.5."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def reset(self):
        self.x, self.g, self.t = self.rng.uniform(-1, 1), self.rng.uniform(-1, 1), 0
        return np.array([self.x - self.g, self.g], np.float32)

    def step(self, a):
        self.x = float(np.clip(self.x + 0.25 * float(a[0]), -2, 2))
        self.t += 1
        return np.array([self.x - self.g, self.g], np.float32), -abs(self.x - self.g), False, self.t >= 10


def _mean_return(policy, episodes=30):
    env, total = _MoveToTarget(123), 0.0
    for _ in range(episodes):
        obs, done = env.reset(), False
        while not done:
            obs, r, term, trunc = env.step(policy(obs))
            total += r
            done = term or trunc
    return total / episodes


def test_learns_a_toy_control_task():
    agent = TD3(2, 1, TD3Config(seed=0, learning_starts=200))
    buf, env = agent.make_buffer(), _MoveToTarget(0)
    obs = env.reset()
    for t in range(1800):
        a = agent.random_action() if t < agent.config.learning_starts else agent.act(obs, explore=True)
        nxt, r, term, trunc = env.step(a)
        buf.add(obs, a, r, nxt, term)
        obs = env.reset() if term or trunc else nxt
        if t >= agent.config.learning_starts:
            agent.update(buf)
    rng = np.random.default_rng(0)
    random_return = _mean_return(lambda o: rng.uniform(-1, 1, 1))
    trained = _mean_return(agent.act)
    assert random_return < -5.0
    assert trained > -1.5, (trained, random_return)


def _bench_args(**kw):
    import argparse

    from supsafe.bench import td3 as bench

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(["--steps", "150", "--repeats", "1", "--learning-starts", "50"])
    for k, v in kw.items():
        setattr(args, k, v)
    return bench, args


def test_bench_td3_reports_its_figures_without_sb3():
    bench, args = _bench_args(no_sb3=True)
    figures = bench.run(args)
    assert figures["env"] in ("supsafe/F1Tenth-v0", "Pendulum-v1")
    assert figures["steps_per_s"] > 0 and figures["steps"] == 150
    assert figures["sb3_steps_per_s"] is None and figures["ratio"] is None
    assert "skipped" in figures["sb3_note"]
    if figures["env"] == "Pendulum-v1":
        assert "fell back" in figures["env_note"]


def test_bench_td3_runs_stable_baselines3_side_by_side():
    pytest.importorskip("stable_baselines3")
    bench, args = _bench_args()
    figures = bench.run(args)
    assert figures["sb3_steps_per_s"] > 0
    assert figures["ratio"] == pytest.approx(figures["steps_per_s"] / figures["sb3_steps_per_s"], rel=0.01)
