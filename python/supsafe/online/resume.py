"""Resuming an online run (``supsafe ros2 train --resume``): the run directory's last checkpoint, which
holds the agent and its replay buffer, checked before anything starts.

The node writes ``checkpoint.pt`` into its run directory every ``checkpoint_every_s`` and at shutdown,
atomically (a process killed while it writes leaves the previous checkpoint whole), so after any
fault the directory's checkpoint is the last whole one; a resumed run starts its agent, optimiser
state and buffer from it and writes its own checkpoints and logs into the same directory.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SupsafeError
from ..rl.checkpoint import load_checkpoint

__all__ = ["CHECKPOINT_NAME", "resume_checkpoint"]

#: The checkpoint file the ROS 2 node writes into its run directory (``out_dir``).
CHECKPOINT_NAME = "checkpoint.pt"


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
