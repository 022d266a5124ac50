"""TD3 (Fujimoto et al. 2018) with the paper's defaults, built for throughput on a CPU.

The networks are tiny (two hidden layers of 100 units), so the cost of an update is dominated by
per-operation overhead rather than arithmetic. This implementation therefore:

* stores each network's parameters in **one flat tensor** (weights are views into it), so Adam,
  Polyak averaging and the inference copy are each a handful of vector operations;
* **fuses the twin critics**: their weights are stacked ([2, in, out]) and both critics run in one
  batched matmul per layer (``torch.baddbmm``);
* computes gradients **by hand** (the backward pass of an MLP is two matmuls and a reduction per layer) into
  preallocated buffers, skipping autograd's graph building and the gradient of the critic's
  weights during the actor step; tests check every gradient against autograd and against two
  plain ``nn.Linear`` critics;
* samples a batch with one ``np.take`` into a tensor that shares memory with numpy;
* runs the twin critics' Adam, and the actor's, as one fused kernel call on the flat tensor;
* acts with a **numpy forward pass** of a copy of the actor refreshed after each actor update
  (several times faster than a torch ``inference_mode`` forward for one observation, see
  ``supsafe bench td3``; and safe to call from another thread while training runs).

Actions are normalised to [-1, 1] inside the algorithm (tanh output); use :func:`scale_action` /
:func:`unscale_action` for environments with other bounds. Transitions that *terminate* do not
bootstrap; *truncated* ones do (the replay buffer stores ``terminated`` only).

Reproducibility: every random draw comes from generators seeded by ``TD3Config.seed``
(torch generators for initialisation and target-policy noise, a numpy ``Generator`` for
exploration; the replay buffer has its own). On the CPU the operations used here are deterministic
for a fixed number of torch threads, so the same seed gives bitwise-identical parameters after N
updates; ``torch.use_deterministic_algorithms`` is not needed. Results may differ between thread
counts or machines (BLAS blocking differs).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import SupsafeError
from ..validation import known_fields
from .replay_buffer import Batch, ReplayBuffer, RowLayout
from .serialization import load_state, save_state, to_storable

__all__ = ["TD3Config", "TD3", "td_target", "scale_action", "unscale_action", "CHECKPOINT_FORMAT",
           "CHECKPOINT_VERSION"]

_FORMAT = "supsafe-td3"
_VERSION = 1
_TWIN = 2  # number of critics

#: The file of :meth:`TD3.save`: the agent's state, optionally its replay buffer, and the caller's
#: ``extra`` values (read back by :func:`supsafe.rl.checkpoint.load_checkpoint`).
CHECKPOINT_FORMAT = "supsafe-checkpoint"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class TD3Config:
    """Hyperparameters of :class:`TD3`. Defaults are those of the paper (Evans et al.), which are
    the TD3 authors' defaults except for the smaller networks and batch."""

    hidden_sizes: tuple[int, ...] = (100, 100)
    """Hidden layer widths (ReLU) of the actor and of each critic."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the twin critics."""
    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam's moment decay rates (torch defaults)."""
    adam_eps: float = 1e-8
    """Adam's denominator epsilon (torch default)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Polyak rate of the target networks: target <- (1 - tau) target + tau online."""
    policy_noise: float = 0.2
    """Std of the Gaussian noise added to the target policy's action (target smoothing)."""
    noise_clip: float = 0.5
    """The target-policy noise is clipped to [-noise_clip, noise_clip]."""
    exploration_noise: float = 0.1
    """Std of the Gaussian noise added by ``act(obs, explore=True)`` (normalised action units)."""
    policy_delay: int = 2
    """Critic updates per actor (and target-network) update."""
    batch_size: int = 100
    """Transitions per gradient step: 100 in simulation, 40 on the car (:meth:`car`)."""
    buffer_size: int = 100_000
    """Replay capacity of :meth:`TD3.make_buffer`; larger than the study's longest run (40k)."""
    learning_starts: int = 100
    """Environment steps with uniformly random actions (:meth:`TD3.random_action`) before the
    training loop lets the policy act and starts updates (SB3's convention)."""
    seed: int = 0
    """Seed of all generators (network initialisation, target noise, exploration, buffer)."""
    device: str = "cpu"
    """Torch device of the networks. Acting always uses the CPU copy of the actor."""
    torch_threads: int | None = 1
    """If set, ``torch.set_num_threads`` at construction (process-wide). One thread is fastest for
    these small networks and leaves the other cores to the simulator and supervisor."""
    flush_denormal: bool = True
    """Treat denormal floats as zero during :meth:`TD3.update` (the CPU's FTZ/DAZ modes, set on
    entry and restored on exit, on the calling thread). Adam's first moment of a weight whose
    gradient has stopped (a dead ReLU unit) decays through the denormal range, where every float
    operation takes a slow microcode path: after a few hundred updates about a tenth of the
    critic's moments are denormal and the optimizer step becomes ~10x slower. Values below 1.2e-38
    are zero either way for learning; results stay deterministic."""

    @classmethod
    def car(cls, **overrides: Any) -> TD3Config:
        """The paper's on-car settings (batch 40)."""
        return cls(**{"batch_size": 40, **overrides})

    def validate(self) -> TD3Config:
        """Raise :class:`SupsafeError` naming the first invalid field; return self."""

        def bad(name: str, why: str) -> SupsafeError:
            return SupsafeError(f"TD3Config.{name} {why}, got {getattr(self, name)!r}")

        def pos_int(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
                raise bad(name, "must be a positive integer")

        hs = self.hidden_sizes
        if not isinstance(hs, (tuple, list)) or not hs or any(
            isinstance(h, bool) or not isinstance(h, int) or h <= 0 for h in hs
        ):
            raise bad("hidden_sizes", "must be a non-empty sequence of positive integers")
        for name in ("policy_delay", "batch_size", "buffer_size"):
            pos_int(name)
        for name in ("actor_lr", "critic_lr", "adam_eps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise bad(name, "must be a positive finite number")
        for name in ("policy_noise", "noise_clip", "exploration_noise"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise bad(name, "must be a non-negative finite number")
        if not (isinstance(self.gamma, (int, float)) and 0.0 <= self.gamma <= 1.0):
            raise bad("gamma", "must be in [0, 1]")
        if not (isinstance(self.tau, (int, float)) and 0.0 < self.tau <= 1.0):
            raise bad("tau", "must be in (0, 1]")
        b = self.adam_betas
        if not (isinstance(b, (tuple, list)) and len(b) == 2 and all(0.0 <= x < 1.0 for x in b)):
            raise bad("adam_betas", "must be two numbers in [0, 1)")
        if isinstance(self.learning_starts, bool) or not isinstance(self.learning_starts, int) or (
            self.learning_starts < 0
        ):
            raise bad("learning_starts", "must be a non-negative integer")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise bad("seed", "must be a non-negative integer")
        if self.torch_threads is not None:
            pos_int("torch_threads")
        if not isinstance(self.flush_denormal, bool):
            raise bad("flush_denormal", "must be True or False")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as exc:
            raise bad("device", f"is not a torch device ({exc})") from None
        return self

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> TD3Config:
        values = known_fields(cls, values)
        for key in ("hidden_sizes", "adam_betas"):
            if key in values and isinstance(values[key], list):
                values[key] = tuple(values[key])
        return cls(**values).validate()


def td_target(reward: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor, gamma: float):
    """TD3's regression target ``r + gamma * (1 - terminated) * next_q``, where ``next_q`` is the
    minimum of the target critics at the smoothed target action. A terminal transition (crash,
    supervisor intervention) does not bootstrap; a truncated one has ``terminated = 0``."""
    return torch.addcmul(reward, 1.0 - terminated, next_q, value=gamma)


def scale_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Normalised action in [-1, 1] -> environment units in [low, high]."""
    return low + (np.asarray(action) + 1.0) * 0.5 * (high - low)


def unscale_action(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Environment units in [low, high] -> normalised action in [-1, 1]."""
    return 2.0 * (np.asarray(action) - low) / (high - low) - 1.0


# ---------------------------------------------------------------------------------------------
# Flat parameter storage and Adam


class _FlatNet:
    """The parameters of one MLP (or of the twin critics) in one contiguous tensor.

    ``layers[l] = (W, b)`` are views: W is [in, out] (x @ W + b), or [2, in, out] / b [2, 1, out]
    when ``twin``. ``grads`` mirror the layout in a flat gradient tensor that the hand-written
    backward pass overwrites (no zeroing, no accumulation)."""

    def __init__(self, sizes: Sequence[int], twin: bool, device: torch.device) -> None:
        self.sizes = tuple(sizes)
        self.twin = twin
        shapes: list[tuple[int, ...]] = []
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            if twin:
                shapes += [(_TWIN, n_in, n_out), (_TWIN, 1, n_out)]
            else:
                shapes += [(n_in, n_out), (n_out,)]
        numel = sum(math.prod(s) for s in shapes)
        self.data = torch.zeros(numel, device=device)
        self.grad = torch.zeros(numel, device=device)
        views = _views(self.data, shapes)
        grads = _views(self.grad, shapes)
        self.layers = [(views[i], views[i + 1]) for i in range(0, len(views), 2)]
        self.grads = [(grads[i], grads[i + 1]) for i in range(0, len(grads), 2)]
        self.shapes = shapes

    def init_(self, gen: torch.Generator) -> None:
        """nn.Linear's default: W, b ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)), per critic."""
        for W, b in self.layers:
            bound = 1.0 / math.sqrt(W.shape[-2])
            W.uniform_(-bound, bound, generator=gen)
            b.uniform_(-bound, bound, generator=gen)


def _views(flat: torch.Tensor, shapes) -> list[torch.Tensor]:
    out, offset = [], 0
    for s in shapes:
        n = math.prod(s)
        out.append(flat[offset : offset + n].view(s))
        offset += n
    return out


class _FlatAdam:
    """Adam on one flat tensor: the arithmetic of ``torch.optim.Adam`` (no weight decay, no
    amsgrad), in one call of the fused kernel torch.optim uses with ``fused=True`` (one pass over
    memory, no Python optimizer machinery), or in seven vector ops where that kernel is absent."""

    _fused = getattr(torch, "_fused_adam_", None)

    def __init__(self, net: _FlatNet, lr: float, betas: tuple[float, float], eps: float) -> None:
        self.net = net
        self.lr, self.beta1, self.beta2, self.eps = lr, betas[0], betas[1], eps
        self.exp_avg = torch.zeros_like(net.data)
        self.exp_avg_sq = torch.zeros_like(net.data)
        self._denom = torch.empty_like(net.data)
        self.step_count = 0
        self._step_t = torch.zeros((), dtype=torch.float32, device=net.data.device)
        self.use_fused = self._fused is not None

    def step(self) -> None:
        self.step_count += 1
        g, p = self.net.grad, self.net.data
        fused = self._fused
        if self.use_fused and fused is not None:  # use_fused: off by choice, or no kernel in this torch
            self._step_t.fill_(self.step_count)  # the kernel reads the step, the caller counts
            fused(
                [p], [g], [self.exp_avg], [self.exp_avg_sq], [], [self._step_t],
                lr=self.lr, beta1=self.beta1, beta2=self.beta2, weight_decay=0.0, eps=self.eps,
                amsgrad=False, maximize=False,
            )
            return
        self.exp_avg.lerp_(g, 1.0 - self.beta1)
        self.exp_avg_sq.mul_(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
        bias1 = 1.0 - self.beta1**self.step_count
        bias2_sqrt = math.sqrt(1.0 - self.beta2**self.step_count)
        torch.sqrt(self.exp_avg_sq, out=self._denom)
        self._denom.div_(bias2_sqrt).add_(self.eps)
        p.addcdiv_(self.exp_avg, self._denom, value=-self.lr / bias1)

    def state_dict(self) -> dict:
        return {
            "exp_avg": self.exp_avg.cpu().clone(),
            "exp_avg_sq": self.exp_avg_sq.cpu().clone(),
            "step": self.step_count,
        }

    def load_state_dict(self, state: dict) -> None:
        self.exp_avg.copy_(state["exp_avg"])
        self.exp_avg_sq.copy_(state["exp_avg_sq"])
        self.step_count = int(state["step"])


# ---------------------------------------------------------------------------------------------
# Forward and backward passes into preallocated buffers


_relu_backward = torch.ops.aten.threshold_backward.grad_input  # ReLU' applied, out= variant


class _Pass:
    """One MLP bound to one input buffer, with its activation and gradient buffers.

    Every view (transposes, the twin-expanded input, slices) is made once here; ``forward`` and
    ``backward`` then run only compute ops writing into existing tensors. The weights are views of
    flat parameter tensors that are only ever updated in place, so the binding stays valid.

    layers:       [(W, b)] with W [in, out] (single) or [2, in, out] (twin critics)
    weight_grads: [(gW, gb)] to overwrite with dL/dθ, or None (no parameter gradient needed)
    input_rows:   rows of the first W whose input gradient backward() returns, or None
    outs, g_hidden: activation / hidden-gradient buffers to use instead of allocating them
    """

    def __init__(
        self, layers, x: torch.Tensor, twin: bool, tanh_out: bool, weight_grads=None, input_rows=None,
        outs=None, g_hidden=None,
    ):
        B = x.shape[0]
        dev = x.device
        lead = (_TWIN, B) if twin else (B,)
        self.twin, self.tanh_out = twin, tanh_out
        self.affine = torch.baddbmm if twin else torch.addmm
        self.matmul = torch.bmm if twin else torch.mm
        self.x = x.unsqueeze(0).expand(_TWIN, -1, -1) if twin else x
        self.W = [W for W, _ in layers]
        self.b = [b for _, b in layers]
        self.W_t = [W.transpose(-1, -2) for W in self.W]
        # outs / g_hidden may be borrowed from a pass whose buffers are dead while this one runs:
        # a smaller working set keeps an update's tensors in the L2 cache.
        self.outs = outs or [torch.zeros(*lead, W.shape[-1], device=dev) for W in self.W]
        self.out = self.outs[-1]
        self.weight_grads = weight_grads
        if weight_grads is not None or input_rows is not None:
            self.h_prev_t = [self.x.transpose(-1, -2)] + [h.transpose(-1, -2) for h in self.outs[:-1]]
            self.g_hidden = g_hidden or [torch.zeros_like(h) for h in self.outs[:-1]]
            self.g_out = torch.zeros_like(self.out)
        if input_rows is not None:
            self.W_in_t = self.W[0][..., input_rows, :].transpose(-1, -2)
            n_in = self.W_in_t.shape[-1]
            self.g_input = torch.zeros(*lead, n_in, device=dev)
        else:
            self.W_in_t = None

    def forward(self) -> torch.Tensor:
        h, last = self.x, len(self.W) - 1
        for layer in range(last + 1):
            out = self.affine(self.b[layer], h, self.W[layer], out=self.outs[layer])
            if layer < last:
                torch.relu_(out)
            h = out
        if self.tanh_out:
            h.tanh_()
        return h

    def backward(self, g_out: torch.Tensor) -> torch.Tensor | None:
        """From dL/d(output) (after tanh) write the weight gradients; return the input gradient."""
        g = g_out
        if self.tanh_out:  # tanh' = 1 - y^2: g - g y^2
            y = self.out
            torch.mul(y, y, out=self.g_out)
            g = torch.addcmul(g_out, g_out, self.g_out, value=-1.0, out=self.g_out)
        sum_dim = 1 if self.twin else 0
        for layer in range(len(self.W) - 1, -1, -1):
            if self.weight_grads is not None:
                gW, gb = self.weight_grads[layer]
                self.matmul(self.h_prev_t[layer], g, out=gW)
                torch.sum(g, dim=sum_dim, keepdim=self.twin, out=gb)
            if layer > 0:
                gh = self.g_hidden[layer - 1]
                self.matmul(g, self.W_t[layer], out=gh)
                _relu_backward(gh, self.outs[layer - 1], 0.0, grad_input=gh)  # in place: gh[h <= 0] = 0
                g = gh
            elif self.W_in_t is not None:
                return self.matmul(g, self.W_in_t, out=self.g_input)
        return None


class _Workspace:
    """Every tensor one update of batch size B needs, allocated once, and the bound passes."""

    def __init__(self, agent: TD3, B: int) -> None:
        o, a, dev = agent.obs_dim, agent.act_dim, agent.device
        layout = RowLayout.of(o, a)
        self.size = B
        self.rows_cpu = torch.zeros(B, layout.width)
        self.rows_np = self.rows_cpu.numpy()
        self.rows = self.rows_cpu if dev.type == "cpu" else torch.zeros(B, layout.width, device=dev)
        r = self.rows
        self.obs, self.reward = r[:, layout.obs], r[:, layout.reward]
        self.next_obs, self.terminated = r[:, layout.next_obs], r[:, layout.terminated]
        self.obs_act = r[:, : o + a]  # the critic's input is a slice of each row: no concatenation
        # Passes that never run at the same time share buffers (the targets' activations are dead
        # once y is computed; the critic's once its gradient is).
        self.critic = _Pass(agent.critic.layers, self.obs_act, twin=True, tanh_out=False,
                            weight_grads=agent.critic.grads)
        c_outs, c_ghid = self.critic.outs, self.critic.g_hidden
        self.actor = _Pass(agent.actor.layers, self.obs, twin=False, tanh_out=True,
                           weight_grads=agent.actor.grads, g_hidden=[g[0] for g in c_ghid])
        self.a_obs_act = torch.zeros(B, o + a, device=dev)
        q1_layers = [(W[0], b[0]) for W, b in agent.critic.layers]
        self.q1 = _Pass(q1_layers, self.a_obs_act, twin=False, tanh_out=False, input_rows=slice(o, o + a),
                        outs=[h[0] for h in c_outs], g_hidden=[g[1] for g in c_ghid])
        self.noise = torch.zeros(B, a, device=dev)
        self.target_actor = _Pass(agent._actor_target_layers, self.next_obs, twin=False, tanh_out=True,
                                  outs=self.actor.outs)
        self.t_obs_act = torch.zeros(B, o + a, device=dev)
        self.target_critic = _Pass(agent._critic_target_layers, self.t_obs_act, twin=True, tanh_out=False,
                                   outs=c_outs)
        self.min_q = torch.zeros(B, 1, device=dev)
        self.diff = torch.zeros(_TWIN, B, 1, device=dev)
        self.diff_flat = self.diff.view(-1)
        self.q1_grad = torch.full((B, 1), -1.0 / B, device=dev)  # d(-mean Q1)/dQ1


# ---------------------------------------------------------------------------------------------


class TD3:
    """Twin Delayed DDPG agent on flat observations and normalised actions.

    ``act`` may be called from one thread (the control loop) while ``update`` runs in another (the
    trainer); ``update``, ``save`` and ``load_state_dict`` themselves must not run concurrently.

    >>> agent = TD3(obs_dim=20, act_dim=1)
    >>> buffer = agent.make_buffer()
    >>> a = agent.act(obs, explore=True)          # np.float32 [1] in [-1, 1]
    >>> buffer.add(obs, a, reward, next_obs, terminated)
    >>> info = agent.update(buffer, n=1)          # {'critic_loss': ..., 'actor_loss': ...}
    >>> agent.save("ckpt.pt", buffer=buffer)      # and TD3.load / supsafe.rl.checkpoint.load_checkpoint
    """

    def __init__(self, obs_dim: int, act_dim: int, config: TD3Config | None = None) -> None:
        for name, v in (("obs_dim", obs_dim), ("act_dim", act_dim)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise SupsafeError(f"TD3: {name} must be a positive integer, got {v!r}")
        self.config = cfg = (config or TD3Config()).validate()
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        if cfg.torch_threads is not None and torch.get_num_threads() != cfg.torch_threads:
            torch.set_num_threads(cfg.torch_threads)
        self.device = torch.device(cfg.device)
        hidden = list(cfg.hidden_sizes)

        # Independent streams: initialisation, target-policy noise, exploration, replay sampling.
        seeds = [int(s) for s in np.random.SeedSequence(cfg.seed).generate_state(4, dtype=np.uint64)]
        init_gen = torch.Generator().manual_seed(seeds[0])  # CPU: same networks on every device
        self._torch_gen = torch.Generator(device=self.device)
        self._torch_gen.manual_seed(seeds[1])
        self._np_rng = np.random.default_rng(seeds[2])
        self._buffer_seed = seeds[3]

        self.actor = _FlatNet([self.obs_dim] + hidden + [self.act_dim], twin=False, device=self.device)
        self.critic = _FlatNet([self.obs_dim + self.act_dim] + hidden + [1], twin=True, device=self.device)
        for net in (self.actor, self.critic):
            cpu = _FlatNet(net.sizes, net.twin, torch.device("cpu"))
            cpu.init_(init_gen)
            net.data.copy_(cpu.data)
        self.actor_target = self.actor.data.clone()
        self.critic_target = self.critic.data.clone()
        self._actor_target_layers = _pair(_views(self.actor_target, self.actor.shapes))
        self._critic_target_layers = _pair(_views(self.critic_target, self.critic.shapes))
        self.actor_opt = _FlatAdam(self.actor, cfg.actor_lr, cfg.adam_betas, cfg.adam_eps)
        self.critic_opt = _FlatAdam(self.critic, cfg.critic_lr, cfg.adam_betas, cfg.adam_eps)
        self.updates = 0  # critic updates so far; the actor is updated when updates % delay == 0
        self._workspaces: dict[int, _Workspace] = {}
        # Loss sums over one update() call, read back once per call (no per-step sync).
        self._losses = torch.zeros(2, device=self.device)
        self._closs, self._aloss = self._losses[0], self._losses[1]

        # Inference copy of the actor (CPU, numpy views), refreshed under a lock after actor updates.
        self._infer_lock = threading.Lock()
        self._infer = self.actor.data.detach().to("cpu", copy=True)
        self._infer_layers = [
            (W.numpy(), b.numpy()) for W, b in _pair(_views(self._infer, self.actor.shapes))
        ]
        self._infer_bufs = [np.zeros(n, np.float32) for n in hidden + [self.act_dim]]

    # ------------------------------------------------------------------------------- acting
    def act(self, obs, explore: bool = False, noise: float | None = None) -> np.ndarray:
        """Action in [-1, 1] for one observation ([obs_dim] -> [act_dim]) or a batch ([n, obs_dim]
        -> [n, act_dim]); with ``explore`` adds N(0, sigma) and clips, sigma = ``noise`` if given
        (a schedule's current value) else ``config.exploration_noise``. Runs a numpy forward pass
        of the current actor (no torch, no autograd); thread-safe against update()."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.shape == (self.obs_dim,)
        if not single and not (x.ndim == 2 and x.shape[1] == self.obs_dim):
            raise SupsafeError(
                f"TD3.act: observation has shape {x.shape}, expected ({self.obs_dim},) or (n, {self.obs_dim})"
            )
        if not np.isfinite(x).all():
            raise SupsafeError("TD3.act: observation contains NaN or infinite values")
        last = len(self._infer_layers) - 1
        with self._infer_lock:
            h = x
            for layer, (W, b) in enumerate(self._infer_layers):
                if single:
                    out = np.matmul(h, W, out=self._infer_bufs[layer])
                    out += b
                else:
                    out = h @ W
                    out += b
                if layer < last:
                    np.maximum(out, 0.0, out=out)
                h = out
            action = np.tanh(h)  # a new array: the caller may keep it
        sigma = self.config.exploration_noise if noise is None else float(noise)
        if not sigma >= 0.0 or math.isinf(sigma):  # also catches NaN
            raise SupsafeError(f"TD3.act: noise must be a non-negative finite number, got {noise!r}")
        if explore and sigma > 0.0:
            action += self._np_rng.normal(0.0, sigma, action.shape).astype(np.float32)
            np.clip(action, -1.0, 1.0, out=action)
        return action

    def random_action(self, n: int | None = None) -> np.ndarray:
        """Uniform random normalised action(s) for the warm-up (``learning_starts``) phase."""
        shape = (self.act_dim,) if n is None else (n, self.act_dim)
        return self._np_rng.uniform(-1.0, 1.0, shape).astype(np.float32)

    def make_buffer(self, capacity: int | None = None) -> ReplayBuffer:
        """A replay buffer of this agent's sizes, seeded from ``config.seed``."""
        capacity = self.config.buffer_size if capacity is None else capacity
        return ReplayBuffer(self.obs_dim, self.act_dim, capacity, seed=self._buffer_seed)

    # ----------------------------------------------------------------------------- training
    def update(self, source: ReplayBuffer | Batch, n: int = 1) -> dict:
        """Run ``n`` TD3 updates (critic every time, actor and targets every ``policy_delay``).

        ``source`` is a :class:`ReplayBuffer` (a fresh batch of ``config.batch_size`` per update)
        or one :class:`Batch` (used for all ``n`` updates). Returns the mean ``critic_loss`` (sum
        of both critics' MSE) and ``actor_loss`` (-mean Q1; NaN if no actor update ran), and the
        running counts ``updates`` and ``actor_updates``."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise SupsafeError(f"TD3.update: n must be a positive integer, got {n!r}")
        if isinstance(source, ReplayBuffer):
            if (source.obs_dim, source.act_dim) != (self.obs_dim, self.act_dim):
                raise SupsafeError(
                    f"TD3.update: buffer holds obs {source.obs_dim} / action {source.act_dim}, "
                    f"agent expects {self.obs_dim} / {self.act_dim}"
                )
            if len(source) == 0:
                raise SupsafeError("TD3.update: the replay buffer is empty")
            ws = self._workspace(self.config.batch_size)
            fill = lambda: source.sample_into(ws.rows_np)  # noqa: E731
        elif isinstance(source, Batch):
            ws = self._workspace(self._check_batch(source))
            self._load_batch(source, ws)
            fill = None
        else:
            raise SupsafeError(f"TD3.update: expected a ReplayBuffer or Batch, got {type(source).__name__}")
        self._losses.zero_()
        actor_steps = 0
        copy_rows = ws.rows is not ws.rows_cpu
        flush = self.config.flush_denormal and not _flushing_denormals()
        if flush:
            torch.set_flush_denormal(True)
        try:
            # No tensor here requires grad (gradients are computed by hand), so no torch.no_grad().
            for _ in range(int(n)):
                if fill is not None:
                    fill()
                    if copy_rows:
                        ws.rows.copy_(ws.rows_cpu, non_blocking=True)
                actor_steps += self._update_once(ws)
        finally:
            if flush:
                torch.set_flush_denormal(False)
        closs, aloss = self._losses.tolist()
        closs /= n
        aloss = aloss / actor_steps if actor_steps else float("nan")
        return {
            "critic_loss": closs,
            "actor_loss": aloss,
            "updates": self.updates,
            "actor_updates": self.actor_opt.step_count,
        }

    def _update_once(self, ws: _Workspace) -> int:
        cfg = self.config
        B = ws.size
        # --- target: r + gamma (1 - d) min_i Q'_i(s', clip(pi'(s') + clip(noise)))
        noise = torch.randn(ws.noise.shape, generator=self._torch_gen, out=ws.noise)
        noise.mul_(cfg.policy_noise).clamp_(-cfg.noise_clip, cfg.noise_clip)
        next_action = ws.target_actor.forward()
        next_action.add_(noise).clamp_(-1.0, 1.0)
        torch.cat((ws.next_obs, next_action), dim=1, out=ws.t_obs_act)
        torch.amin(ws.target_critic.forward(), dim=0, out=ws.min_q)
        y = td_target(ws.reward, ws.terminated, ws.min_q, cfg.gamma)
        # --- critics: L = sum_i mean_b (Q_i - y)^2
        diff = torch.sub(ws.critic.forward(), y, out=ws.diff)
        self._closs.add_(torch.dot(ws.diff_flat, ws.diff_flat), alpha=1.0 / B)
        diff.mul_(2.0 / B)  # dL/dQ
        ws.critic.backward(diff)
        self.critic_opt.step()
        self.updates += 1
        if self.updates % cfg.policy_delay:
            return 0
        # --- actor: maximise Q1(s, pi(s)); the critic's weights are constants here
        torch.cat((ws.obs, ws.actor.forward()), dim=1, out=ws.a_obs_act)
        self._aloss.sub_(ws.q1.forward().sum(), alpha=1.0 / B)
        ws.actor.backward(ws.q1.backward(ws.q1_grad))
        self.actor_opt.step()
        # --- targets and the inference copy
        self.actor_target.lerp_(self.actor.data, cfg.tau)
        self.critic_target.lerp_(self.critic.data, cfg.tau)
        with self._infer_lock:
            self._infer.copy_(self.actor.data)
        return 1

    def _workspace(self, batch_size: int) -> _Workspace:
        ws = self._workspaces.get(batch_size)
        if ws is None:
            ws = _Workspace(self, batch_size)
            self._workspaces[batch_size] = ws
        return ws

    def _check_batch(self, batch: Batch) -> int:
        B = len(batch)
        if B == 0:
            raise SupsafeError("TD3.update: empty batch")
        want = {
            "obs": (B, self.obs_dim),
            "action": (B, self.act_dim),
            "reward": (B, 1),
            "next_obs": (B, self.obs_dim),
            "terminated": (B, 1),
        }
        for name, shape in want.items():
            got = tuple(getattr(batch, name).shape)
            if got != shape and not (name in ("reward", "terminated") and got == (B,)):
                raise SupsafeError(f"TD3.update: batch.{name} has shape {got}, expected {shape}")
        return B

    def _load_batch(self, batch: Batch, ws: _Workspace) -> None:
        layout = RowLayout.of(self.obs_dim, self.act_dim)
        for name in ("obs", "action", "reward", "next_obs", "terminated"):
            value = torch.as_tensor(np.asarray(getattr(batch, name), dtype=np.float32))
            ws.rows[:, getattr(layout, name)] = value.reshape(ws.size, -1).to(self.device)

    # ------------------------------------------------------------------------------ queries
    def q_values(self, obs, action) -> np.ndarray:
        """Both critics' Q(s, a) for a batch of normalised actions: [2, n] (diagnostics, tests)."""
        x = np.concatenate([np.asarray(obs, np.float32), np.asarray(action, np.float32)], axis=1)
        x = torch.as_tensor(x, device=self.device)
        with torch.no_grad():
            q = _Pass(self.critic.layers, x, twin=True, tanh_out=False).forward()
        return q[..., 0].cpu().numpy().copy()

    def actor_module(self) -> torch.nn.Sequential:
        """A standalone ``nn.Sequential`` copy of the actor (for export, e.g. TorchScript/ONNX)."""
        mods: list[torch.nn.Module] = []
        last = len(self.actor.layers) - 1
        for layer, (W, b) in enumerate(self.actor.layers):
            lin = torch.nn.Linear(W.shape[0], W.shape[1])
            with torch.no_grad():
                lin.weight.copy_(W.t())
                lin.bias.copy_(b)
            mods += [lin, torch.nn.ReLU() if layer < last else torch.nn.Tanh()]
        return torch.nn.Sequential(*mods)

    # ------------------------------------------------------------------ deployable policies
    ACTORS = ("online", "target")

    def actor_params(self, which: str = "online") -> torch.Tensor:
        """A CPU copy of the actor's flat parameters: ``"online"`` (the actor being trained) or
        ``"target"`` (its Polyak average, the target actor: an exponential moving average over
        about 1/tau actor updates, which changes far less from one update to the next)."""
        if which == "online":
            return self.actor.data.detach().to("cpu", copy=True)
        if which == "target":
            return self.actor_target.detach().to("cpu", copy=True)
        raise SupsafeError(f"TD3: unknown actor {which!r} (expected one of: {', '.join(self.ACTORS)})")

    def with_actor(self, params: torch.Tensor | str) -> TD3:
        """A copy of this agent whose (online) actor has ``params`` (from :meth:`actor_params`, or
        ``"online"``/``"target"``): the deployable policy of a training snapshot. Critics,
        optimiser state and generators are copied as they are."""
        if isinstance(params, str):
            params = self.actor_params(params)
        params = torch.as_tensor(params)
        if tuple(params.shape) != (self.actor.data.numel(),):
            raise SupsafeError(
                f"TD3: actor parameters have shape {tuple(params.shape)}, expected ({self.actor.data.numel()},)"
            )
        state = self.state_dict()
        state["actor"] = params.to("cpu", copy=True)
        other = TD3(self.obs_dim, self.act_dim, self.config)
        other.load_state_dict(state)
        return other

    # ------------------------------------------------------------------------- persistence
    def state_dict(self) -> dict:
        """Everything that determines future updates and actions (CPU tensors and plain values)."""
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "config": self.config.to_dict(),
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "actor": self.actor.data.cpu().clone(),
            "critic": self.critic.data.cpu().clone(),
            "actor_target": self.actor_target.cpu().clone(),
            "critic_target": self.critic_target.cpu().clone(),
            "actor_adam": self.actor_opt.state_dict(),
            "critic_adam": self.critic_opt.state_dict(),
            "updates": self.updates,
            "torch_rng": self._torch_gen.get_state(),
            "np_rng": self._np_rng.bit_generator.state,
            "buffer_seed": self._buffer_seed,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`. A state for other observation/action sizes or network widths
        raises :class:`SupsafeError` and leaves the agent unchanged."""
        if not isinstance(state, dict) or state.get("format") != _FORMAT:
            raise SupsafeError("TD3: not a supsafe TD3 state")
        if state.get("version") != _VERSION:
            raise SupsafeError(f"TD3: state version {state.get('version')} is not supported (expected {_VERSION})")
        if state["obs_dim"] != self.obs_dim:
            raise SupsafeError(
                f"TD3: checkpoint was trained on observations of size {state['obs_dim']}, "
                f"this agent (environment) uses {self.obs_dim}"
            )
        if state["act_dim"] != self.act_dim:
            raise SupsafeError(
                f"TD3: checkpoint has actions of size {state['act_dim']}, this agent uses {self.act_dim}"
            )
        hidden = tuple(state["config"]["hidden_sizes"])
        if hidden != tuple(self.config.hidden_sizes):
            raise SupsafeError(
                f"TD3: checkpoint has hidden layers {hidden}, this agent has {tuple(self.config.hidden_sizes)}"
            )
        for key, n in (("actor", self.actor.data.numel()), ("critic", self.critic.data.numel())):
            for name in (key, f"{key}_target"):
                if tuple(state[name].shape) != (n,):
                    raise SupsafeError(
                        f"TD3: checkpoint tensor {name} has shape {tuple(state[name].shape)}, expected ({n},)")
        np_rng = np.random.default_rng()
        np_rng.bit_generator.state = state["np_rng"]
        self.actor.data.copy_(state["actor"])
        self.critic.data.copy_(state["critic"])
        self.actor_target.copy_(state["actor_target"])
        self.critic_target.copy_(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_adam"])
        self.critic_opt.load_state_dict(state["critic_adam"])
        self.updates = int(state["updates"])
        self._torch_gen.set_state(state["torch_rng"])
        self._np_rng = np_rng
        self._buffer_seed = int(state["buffer_seed"])
        with self._infer_lock:
            self._infer.copy_(self.actor.data)

    def save(self, path: str | Path, buffer: ReplayBuffer | None = None, extra: dict | None = None) -> Path:
        """Write a checkpoint atomically: this agent, optionally its replay ``buffer``, and ``extra``
        (plain values: numbers, strings, lists, dicts, numpy arrays, tensors; e.g. a training loop's
        counters). Read it with :meth:`load` or :func:`supsafe.rl.checkpoint.load_checkpoint`."""
        if buffer is not None and (buffer.obs_dim, buffer.act_dim) != (self.obs_dim, self.act_dim):
            raise SupsafeError(
                f"checkpoint: buffer sizes obs {buffer.obs_dim} / action {buffer.act_dim} do not match the "
                f"agent's {self.obs_dim} / {self.act_dim}"
            )
        payload = {
            "agent": self.state_dict(),
            "buffer": None if buffer is None else to_storable(buffer.state_dict()),
            "extra": to_storable(dict(extra or {})),
        }
        return save_state(path, payload, kind=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION)

    @classmethod
    def load(cls, path: str | Path, obs_dim: int | None = None, act_dim: int | None = None, **overrides) -> TD3:
        """The agent of a checkpoint; ``obs_dim``/``act_dim`` given are checked against it.
        ``overrides`` replace run-time config fields (``device``, ``torch_threads``)."""
        payload = load_state(path, kind=CHECKPOINT_FORMAT, version=CHECKPOINT_VERSION, what="checkpoint")
        return cls.from_state_dict(payload.get("agent", {}), obs_dim, act_dim, source=path, **overrides)

    @classmethod
    def from_state_dict(cls, state: dict, obs_dim: int | None = None, act_dim: int | None = None, *,
                        source: str | Path = "the state", **overrides: Any) -> TD3:
        """A new agent restored from :meth:`state_dict`. ``obs_dim``/``act_dim``, when given (the
        environment's sizes), must match the state's, else :class:`SupsafeError` says which differs
        (naming ``source``, e.g. the checkpoint's path). ``overrides`` replace config fields that do
        not change the learned function (``device``, ``torch_threads``)."""
        if not isinstance(state, dict):
            raise SupsafeError(f"checkpoint: {source} holds no agent state")
        for name, want in (("obs_dim", obs_dim), ("act_dim", act_dim)):
            if want is not None and state.get(name) != want:
                what = "observations" if name == "obs_dim" else "actions"
                raise SupsafeError(
                    f"checkpoint: {source} was made for {what} of size {state.get(name)}, "
                    f"but the environment has {want}"
                )
        allowed = {"device", "torch_threads"}
        if set(overrides) - allowed:
            raise SupsafeError(f"checkpoint: only {sorted(allowed)} can be overridden, got {sorted(overrides)}")
        try:
            config = TD3Config.from_dict({**state["config"], **overrides})
            agent = cls(state["obs_dim"], state["act_dim"], config)
            agent.load_state_dict(state)
        except (KeyError, TypeError, ValueError, IndexError, RuntimeError) as exc:  # parts missing or mistyped
            detail = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise SupsafeError(f"checkpoint: {source} holds a damaged agent state ({detail})") from None
        return agent


_DENORMAL, _ONE = np.float32(1e-40), np.float32(1.0)


def _flushing_denormals() -> bool:
    """Whether this thread already runs with denormals treated as zero (so update() leaves it)."""
    return bool(_DENORMAL * _ONE == 0.0)


def _pair(views: list[torch.Tensor]) -> list[tuple[torch.Tensor, torch.Tensor]]:
    return [(views[i], views[i + 1]) for i in range(0, len(views), 2)]
