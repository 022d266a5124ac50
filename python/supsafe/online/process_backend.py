"""TD3 updates in a child process (``OnlineTrainer.start("process")``): the control loop never waits
for the GIL. The control process appends transitions to a shared-memory ring and reads the actor's
parameters from shared memory (:class:`ActorView`); the child (:func:`process_main`) stores the
transitions, runs the updates granted and publishes the actor.

The control process keeps its own copy of the transitions too (the replay buffer it started the
child with, topped up from the ring every :data:`MIRROR_EVERY` rows and when the child is gone): a
child that dies — killed, out of memory — takes its buffer with it, and the transitions it had
stored must not go with it."""

from __future__ import annotations

import io
import multiprocessing as mp
import signal
from multiprocessing import shared_memory

import numpy as np
import torch

from ..errors import SupsafeError
from ..rl.replay_buffer import ReplayBuffer
from ..rl.td3 import TD3

__all__ = ["ProcessBackend", "ActorView", "process_main", "state_to_bytes", "state_from_bytes", "MIRROR_EVERY"]


_C_WRITTEN, _C_GRANTED, _C_DONE, _C_STORED, _C_SEQ, _C_STOP, _C_DROPPED, _C_ERROR = range(8)
_RING_ROWS = 4096
#: Ring rows the control process copies into its own buffer at a time (far below the ring's size, so
#: a row is copied before it is overwritten; in bulk, so that a tick pays almost nothing for it).
MIRROR_EVERY = 256


class ActorView:
    """The agent's actor for the control process: a numpy forward pass over a local copy of the
    parameters, refreshed from shared memory when the trainer published new ones (a sequence
    counter, odd while writing: a torn copy is never used)."""

    def __init__(self, shared: np.ndarray, counters: np.ndarray, sizes, noise: float, seed: int) -> None:
        self._shared, self._ctr = shared, counters
        self._flat = shared.copy()
        self._seq = int(counters[_C_SEQ])
        self._layers = []
        off = 0
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            W = self._flat[off:off + n_in * n_out].reshape(n_in, n_out)
            off += n_in * n_out
            b = self._flat[off:off + n_out]
            off += n_out
            self._layers.append((W, b))
        self._noise = float(noise)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xAC7]))

    def refresh(self) -> None:
        s1 = int(self._ctr[_C_SEQ])
        if s1 == self._seq or s1 & 1:
            return
        tmp = self._shared.copy()
        if int(self._ctr[_C_SEQ]) == s1:  # not rewritten meanwhile
            self._flat[:] = tmp
            self._seq = s1

    def act(self, obs: np.ndarray, explore: bool) -> np.ndarray:
        self.refresh()
        h = np.asarray(obs, dtype=np.float32)
        last = len(self._layers) - 1
        for k, (W, b) in enumerate(self._layers):
            h = h @ W + b
            if k < last:
                np.maximum(h, 0.0, out=h)
        a = np.tanh(h)
        if explore and self._noise > 0:
            a = np.clip(a + self._rng.normal(0.0, self._noise, a.shape).astype(np.float32), -1.0, 1.0)
        return a


class ProcessBackend:
    """TD3 updates in a child process, so that training never holds the control loop's GIL.

    Shared memory carries the transitions (a ring the control loop appends to), the actor's
    parameters (published by the trainer after every actor update) and counters with one writer
    each (rows written, updates granted / done, transitions stored, parameter sequence, stop,
    dropped, error). A pipe carries checkpoints and, at the end, the trained agent and buffer back
    into the control process's objects. ``buffer`` also receives every transition pushed (see the
    module doc), so that it is whole even when the child dies."""

    def __init__(self, agent, buffer, *, learning_starts: int, backlog_limit: int) -> None:
        self._width = buffer.layout.width
        self._layout = buffer.layout
        n_par = int(agent.actor.data.numel())
        self._shm = [shared_memory.SharedMemory(create=True, size=max(1, size)) for size in
                     (_RING_ROWS * self._width * 4, n_par * 4, 8 * 8)]
        # Views of the shared memory; stop() drops them (None) before it unmaps the memory.
        ring = np.ndarray((_RING_ROWS, self._width), np.float32, buffer=self._shm[0].buf)
        par = np.ndarray((n_par,), np.float32, buffer=self._shm[1].buf)
        ctr = np.ndarray((8,), np.int64, buffer=self._shm[2].buf)
        ctr[:] = 0
        par[:] = agent.actor.data.detach().cpu().numpy()
        self._ring: np.ndarray | None = ring
        self._par: np.ndarray | None = par
        self._ctr: np.ndarray | None = ctr
        self.actor = ActorView(par, ctr, [agent.obs_dim, *agent.config.hidden_sizes, agent.act_dim],
                               agent.config.exploration_noise, agent.config.seed)
        ctx = mp.get_context("spawn")
        # A bare semaphore, not an Event: Event.set() waits for each sleeping waiter to acknowledge its
        # wake-up, so a child killed while it waits would hang the control loop's next grant forever.
        self._wake = ctx.Semaphore(0)
        self._conn, child = ctx.Pipe()
        spec = {
            "shm": [s.name for s in self._shm], "width": self._width, "n_par": n_par,
            # bytes, not tensors: pickling tensors to a spawned process shares their storage
            # through file descriptors, which is fragile; the child loads these weights-only
            "agent": state_to_bytes(agent.state_dict()), "buffer": buffer.state_dict(),
            "learning_starts": int(learning_starts),
        }
        self._proc = ctx.Process(target=process_main, args=(spec, child, self._wake), name="supsafe-online-trainer",
                                 daemon=True)
        self._proc.start()
        child.close()
        self._limit = int(backlog_limit)
        self.dropped = 0
        self._final = (0, 0, 0)
        self._mirror = buffer
        self.mirrored = 0  #: ring rows copied into the control process's buffer

    # control-process side ------------------------------------------------------------------
    def _counters(self) -> np.ndarray:
        if self._ctr is None:
            raise SupsafeError("the online trainer's process was stopped")
        return self._ctr

    def push(self, obs, action, reward, next_obs, terminated) -> bool:
        ctr, ring = self._counters(), self._ring
        assert ring is not None  # released only with the counters
        w = int(ctr[_C_WRITTEN])
        if w - int(ctr[_C_STORED]) >= _RING_ROWS:
            return False  # the trainer is more than _RING_ROWS transitions behind: it is not running
        row = ring[w % _RING_ROWS]
        L = self._layout
        row[L.obs] = obs
        row[L.action] = action
        row[L.reward] = reward
        row[L.next_obs] = next_obs
        row[L.terminated] = float(terminated)
        ctr[_C_WRITTEN] = w + 1  # after the row: the trainer reads only complete rows
        if w + 1 - self.mirrored >= MIRROR_EVERY:
            self._sync_mirror()
        return True

    def _sync_mirror(self) -> None:
        """Copy the ring rows written since the last copy into the control process's buffer."""
        ctr, ring = self._ctr, self._ring
        if ctr is None or ring is None:
            return
        w = int(ctr[_C_WRITTEN])
        if w <= self.mirrored:
            return
        rows = ring[np.arange(self.mirrored, w) % _RING_ROWS]
        L = self._layout
        self._mirror.add(rows[:, L.obs], rows[:, L.action], rows[:, L.reward][:, 0], rows[:, L.next_obs],
                         rows[:, L.terminated][:, 0] > 0.5)
        self.mirrored = w

    def grant(self, n: int, cap: bool) -> None:
        ctr = self._counters()
        g = int(ctr[_C_GRANTED]) + n
        if cap:
            done = int(ctr[_C_DONE])
            if g - done > self._limit:
                self.dropped += g - done - self._limit
                g = done + self._limit
        ctr[_C_GRANTED] = g
        self._wake.release()

    def pending(self) -> int:
        return max(0, int(self._ctr[_C_GRANTED]) - int(self._ctr[_C_DONE])) if self._ctr is not None else 0

    @property
    def updates(self) -> int:
        return int(self._ctr[_C_DONE]) if self._ctr is not None else self._final[0]

    @property
    def stored(self) -> int:
        return int(self._ctr[_C_STORED]) if self._ctr is not None else self._final[1]

    @property
    def dropped_total(self) -> int:
        return self.dropped + (int(self._ctr[_C_DROPPED]) if self._ctr is not None else self._final[2])

    def alive(self) -> bool:
        return self._proc.is_alive() and not self._counters()[_C_ERROR]

    def death(self) -> str:
        """How the child ended, in words (``killed by SIGKILL``, ``exit status 1``); empty while it runs."""
        if self._proc.is_alive():
            return "failed" if self._ctr is not None and self._ctr[_C_ERROR] else ""
        code = self._proc.exitcode
        if code is None:
            return "ended"
        if code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit status {code}"

    def _died(self) -> SupsafeError:
        return SupsafeError(f"the online trainer's process died ({self.death() or 'stopped answering'}): its updates "
                            "since the last checkpoint are lost, the transitions are kept")

    @property
    def pid(self) -> int:
        pid = self._proc.pid
        if pid is None:  # only before start(), which the constructor calls
            raise SupsafeError("the online trainer's process has not started")
        return pid

    def checkpoint(self, path, extra: dict, wait: bool) -> None:
        if not self._proc.is_alive():
            raise self._died()
        try:
            self._conn.send(("checkpoint", str(path), extra))
        except OSError:  # the child died meanwhile: the pipe is broken
            raise self._died() from None
        self._wake.release()
        if wait:
            self._reply("checkpointed")

    def _receive(self, timeout: float, what: str):
        """The child's next message; a dead child (its end of the pipe closed) is a SupsafeError."""
        try:
            if not self._conn.poll(timeout):
                raise SupsafeError(f"the online trainer's process did not answer ({what})")
            kind, payload = self._conn.recv()
        except (EOFError, OSError):
            raise self._died() from None
        if kind == "error":
            raise SupsafeError(f"the online trainer's process failed: {payload}")
        return kind, payload

    def _reply(self, what: str, timeout: float = 120.0):
        return self._receive(timeout, what)[1]

    def stop(self, agent, buffer) -> dict:
        """Stop the child after it stored every transition; its agent and buffer replace ``agent``'s
        and ``buffer``'s state. Returns the last update's losses. A child that died raises
        :class:`SupsafeError` at once; ``buffer`` then holds every transition pushed (``agent`` is
        left as it was)."""
        ctr = self._counters()
        final = False
        try:
            ctr[_C_STOP] = 1
            self._wake.release()
            if not self._proc.is_alive():
                raise self._died()
            while True:  # checkpoint acknowledgements may still be queued before the final state
                kind, payload = self._receive(120.0, "stop")
                if kind == "final":
                    break
            agent_state, buffer_state, losses = payload
            agent.load_state_dict(state_from_bytes(agent_state))
            buffer.load_state_dict(buffer_state)
            final = True
        finally:
            if not final:  # the child's buffer is lost: complete the control process's copy from the ring
                self._sync_mirror()
            self._proc.join(10.0)
            if self._proc.is_alive():
                self._proc.kill()
            self._conn.close()
            # Keep the final counts, then drop every view of the shared memory before unmapping it.
            self.dropped += max(0, int(ctr[_C_GRANTED]) - int(ctr[_C_DONE]))  # granted, never run
            self._final = (int(ctr[_C_DONE]), int(ctr[_C_STORED]), int(ctr[_C_DROPPED]))
            del ctr
            self._ring = self._par = self._ctr = None
            del self.actor  # its copies of the views too
            for s in self._shm:
                s.close()
                s.unlink()
        return losses


def state_to_bytes(state: dict) -> bytes:
    """A state dict as ``torch.save`` bytes (to send to or from the child)."""
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def state_from_bytes(data: bytes) -> dict:
    """What :func:`state_to_bytes` made, read weights-only."""
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)


def process_main(spec: dict, conn, wake) -> None:
    """The child: store the transitions it finds in the ring, run the updates granted, publish the
    actor, answer checkpoint requests, and at stop send the agent and buffer back."""
    shms = [shared_memory.SharedMemory(name=n) for n in spec["shm"]]
    ctr = None
    try:
        torch.set_num_threads(1)
        width = spec["width"]
        ring = np.ndarray((_RING_ROWS, width), np.float32, buffer=shms[0].buf)
        par = np.ndarray((spec["n_par"],), np.float32, buffer=shms[1].buf)
        ctr = np.ndarray((8,), np.int64, buffer=shms[2].buf)
        agent = TD3.from_state_dict(state_from_bytes(spec["agent"]))
        buffer = ReplayBuffer.from_state_dict(spec["buffer"])
        L = buffer.layout
        read = 0
        losses: dict = {}
        actor_updates = agent.actor_opt.step_count

        def drain() -> None:
            nonlocal read
            w = int(ctr[_C_WRITTEN])
            while read < w:
                row = ring[read % _RING_ROWS]
                buffer.add(row[L.obs], row[L.action], row[L.reward][0], row[L.next_obs], row[L.terminated][0] > 0.5)
                read += 1
            ctr[_C_STORED] = read

        while True:
            wake.acquire(timeout=0.05)
            while wake.acquire(block=False):  # one pass serves every wake-up so far
                pass
            drain()
            while int(ctr[_C_DONE]) < int(ctr[_C_GRANTED]) and not ctr[_C_STOP]:
                drain()
                if len(buffer) == 0 or read < max(spec["learning_starts"], 1):
                    ctr[_C_DROPPED] += int(ctr[_C_GRANTED]) - int(ctr[_C_DONE])
                    ctr[_C_DONE] = int(ctr[_C_GRANTED])
                    break
                losses = agent.update(buffer, 1)
                ctr[_C_DONE] += 1
                if agent.actor_opt.step_count != actor_updates:  # publish the new actor
                    actor_updates = agent.actor_opt.step_count
                    ctr[_C_SEQ] += 1
                    par[:] = agent.actor.data.numpy()
                    ctr[_C_SEQ] += 1
            while conn.poll():
                kind, path, extra = conn.recv()
                if kind == "checkpoint":
                    drain()
                    agent.save(path, buffer=buffer, extra=extra)
                    conn.send(("checkpointed", path))
            if ctr[_C_STOP]:
                drain()
                conn.send(("final", (state_to_bytes(agent.state_dict()), buffer.state_dict(), losses)))
                return
    except BaseException as exc:  # noqa: BLE001 - reported to the control process
        try:
            if ctr is not None:
                ctr[_C_ERROR] = 1
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        except Exception:  # noqa: BLE001
            pass
    finally:
        for s in shms:
            s.close()
