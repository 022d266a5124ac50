"""Resuming an online run (``supsafe ros2 train --resume``): the run directory's last checkpoint, which
holds the agent and its replay buffer, checked before anything starts.

The node writes ``checkpoint.pt`` into its run directory every ``checkpoint_every_s`` and at shutdown,
atomically (a process killed while it writes leaves the previous checkpoint whole), so after any
fault the directory's checkpoint is the last whole one; a resumed run starts its agent, optimiser
state and buffer from it and writes its own checkpoints and logs into the same directory. The logs
an earlier session left there (its ticks, steps, recording and summary, which the resumed node
would overwrite at its shutdown) are set aside first as ``<name>.session<k>.<ext>``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SupsafeError
from ..rl.checkpoint import load_checkpoint

__all__ = ["CHECKPOINT_NAME", "SESSION_LOGS", "resume_checkpoint", "set_aside_session_logs"]

#: The checkpoint file the ROS 2 node writes into its run directory (``out_dir``).
CHECKPOINT_NAME = "checkpoint.pt"
#: The logs the node writes into its run directory at shutdown, one set per session.
SESSION_LOGS = ("ticks.csv", "steps.csv", "recording.csv", "summary.json")


def resume_checkpoint(run_dir, obs_dim: int = 20, act_dim: int = 1) -> Path:
    """The checkpoint to continue the online run in ``run_dir`` from: ``run_dir/checkpoint.pt``,
    loaded once to check that it is whole, fits the car's agent (``obs_dim``, ``act_dim``) and holds
    a replay buffer. Anything else raises :class:`SupsafeError` in one line."""
    if run_dir is None or str(run_dir) == "":
        raise SupsafeError("--resume needs the run directory to continue (-o DIR)")
    run = Path(run_dir)
    path = run / CHECKPOINT_NAME
    if not run.is_dir():
        raise SupsafeError(f"cannot resume: there is no run directory {run} (start the run without --resume)")
    if not path.is_file():
        raise SupsafeError(f"cannot resume: {run} has no {CHECKPOINT_NAME} (no earlier run saved one there; "
                           "start without --resume)")
    ck = load_checkpoint(path, obs_dim=obs_dim, act_dim=act_dim)
    if ck.buffer is None:
        raise SupsafeError(f"cannot resume: {path} holds no replay buffer (an agent to drive, not a run to continue)")
    return path


def set_aside_session_logs(run_dir) -> list:
    """Rename the logs of :data:`SESSION_LOGS` in ``run_dir`` to ``<stem>.session<k><suffix>``, ``k``
    the first number no earlier session took (the same for all of them), so that a resumed session
    does not overwrite them. Returns the new paths (none when there were no logs)."""
    run = Path(run_dir)
    present = [run / name for name in SESSION_LOGS if (run / name).is_file()]
    if not present:
        return []
    k = 1
    while any((run / f"{Path(n).stem}.session{k}{Path(n).suffix}").exists() for n in SESSION_LOGS):
        k += 1
    moved = []
    for path in present:
        target = path.with_name(f"{path.stem}.session{k}{path.suffix}")
        path.rename(target)
        moved.append(target)
    return moved
