"""supsafe: a viability-kernel safety supervisor for online RL on F1Tenth cars.

The public API, in the order a user meets it::

    import supsafe

    track = supsafe.load_map("lab17")                       # a shipped map, or a map_server yaml
    kernel = supsafe.build_kernel(track, "paper")           # or supsafe.get_kernel(track) (cached)
    supervisor = supsafe.make_supervisor(track, kernel)
    act = supsafe.supervise_action(supervisor, state, agent_action, max_steer=0.4, speed=2.0)

The training stack (``TD3``, ``train``, ``evaluate_agent`` ...) is imported on first use, so that
``import supsafe`` stays fast and does not import torch.
"""

# In a CMake build tree the extension lives in ${build}/python/supsafe; let the package span both.
__path__ = __import__("pkgutil").extend_path(__path__, __name__)

import importlib  # noqa: E402

import gymnasium as _gym  # noqa: E402

from . import _compat, _core  # noqa: E402
from ._core import (  # noqa: E402
    Centerline,
    KernelParams,
    OccupancyGrid,
    Supervisor,
    SupervisorParams,
    SupervisorStatus,
    VehicleParams,
    ViabilityKernel,
)
from .errors import SupsafeError  # noqa: E402
from .safety.kernel import build_kernel, kernel_params, load_kernel  # noqa: E402
from .safety.kernel_cache import get_kernel  # noqa: E402
from .safety.supervised_action import SupervisedAction, supervise_action  # noqa: E402
from .safety.supervisor import make_supervisor  # noqa: E402
from .sim.drive_command import DriveCommand  # noqa: E402
from .sim.env import F1TenthEnv  # noqa: E402
from .sim.env_options import EnvOptions  # noqa: E402
from .sim.wrappers import BaselineReward, SupervisorWrapper  # noqa: E402
from .track.generator import generate_track, write_track  # noqa: E402
from .track.maps import TrackMap, load_map  # noqa: E402

__version__ = _core.__version__

#: Public names that need torch, imported on first access: name -> its module.
_LAZY = {
    "TD3": "supsafe.rl.td3",
    "TD3Config": "supsafe.rl.td3",
    "TrainConfig": "supsafe.rl.train_config",
    "train": "supsafe.rl.training",
    "EvalConfig": "supsafe.rl.evaluation",
    "evaluate_agent": "supsafe.rl.evaluation",
}

__all__ = [
    # maps and tracks
    "load_map",
    "TrackMap",
    "OccupancyGrid",
    "Centerline",
    "generate_track",
    "write_track",
    # the viability kernel
    "KernelParams",
    "ViabilityKernel",
    "kernel_params",
    "build_kernel",
    "load_kernel",
    "get_kernel",
    # the supervisor
    "Supervisor",
    "SupervisorParams",
    "SupervisorStatus",
    "make_supervisor",
    "supervise_action",
    "SupervisedAction",
    # simulation
    "VehicleParams",
    "F1TenthEnv",
    "EnvOptions",
    "DriveCommand",
    "SupervisorWrapper",
    "BaselineReward",
    # learning (imported on first use)
    "TD3",
    "TD3Config",
    "TrainConfig",
    "train",
    "EvalConfig",
    "evaluate_agent",
    "SupsafeError",
    "__version__",
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'supsafe' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is a plain attribute
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_LAZY))


# Old (flat) module paths keep working for one release, with a DeprecationWarning.
_compat.install()

# gymnasium environments: gymnasium.make("supsafe/F1Tenth-v0") and make_vec(...) after `import supsafe`.
if "supsafe/F1Tenth-v0" not in _gym.registry:
    _gym.register(
        id="supsafe/F1Tenth-v0",
        entry_point="supsafe.sim.env:F1TenthEnv",
        vector_entry_point="supsafe.sim.vector_env:F1TenthVectorEnv",
    )
