"""supsafe: a viability-kernel safety supervisor for online RL on F1Tenth cars."""

# In a CMake build tree the extension lives in ${build}/python/supsafe; let the package span both.
__path__ = __import__("pkgutil").extend_path(__path__, __name__)

from . import _core  # noqa: E402

__version__ = _core.__version__
__all__ = ["__version__"]

# gymnasium environments: gymnasium.make("supsafe/F1Tenth-v0") and make_vec(...) after `import supsafe`.
from .sim import env  # noqa: E402,F401
import gymnasium as _gym  # noqa: E402

if "supsafe/F1Tenth-v0" not in _gym.registry:
    _gym.register(
        id="supsafe/F1Tenth-v0",
        entry_point="supsafe.sim.env:F1TenthEnv",
        vector_entry_point="supsafe.sim.vector_env:F1TenthVectorEnv",
    )
