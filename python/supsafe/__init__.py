"""supsafe: a viability-kernel safety supervisor for online RL on F1Tenth cars."""

# In a CMake build tree the extension lives in ${build}/python/supsafe; let the package span both.
__path__ = __import__("pkgutil").extend_path(__path__, __name__)

from . import _core  # noqa: E402

__version__ = _core.__version__
__all__ = ["__version__"]
