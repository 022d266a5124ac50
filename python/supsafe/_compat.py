"""Old import paths, kept for one release: the flat modules of supsafe 0.x moved into subpackages.

:func:`install` puts a meta-path finder in front of the import system that answers each old module
name with the module it moved to (the same module object, so ``supsafe.kernel.build_kernel is
supsafe.safety.kernel.build_kernel``) and issues a :class:`DeprecationWarning` naming the new path,
once per process and old name (after that the alias sits in ``sys.modules``).

``supsafe.sim`` and ``supsafe.online`` cannot be aliased: they are the new packages themselves
(the old ``supsafe.sim`` module is :mod:`supsafe.sim.simulator`, the old ``supsafe.online`` is
:mod:`supsafe.online.trainer`); the CHANGELOG says so.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from collections.abc import Sequence
from types import ModuleType

__all__ = ["MOVED_MODULES", "install"]

#: Old module -> the module it is now.
MOVED_MODULES = {
    "supsafe.kernel": "supsafe.safety.kernel",
    "supsafe.supervisor": "supsafe.safety.supervisor",
    "supsafe.maps": "supsafe.track.maps",
    "supsafe.track_generator": "supsafe.track.generator",
    "supsafe.vehicle": "supsafe.sim.vehicle",
    "supsafe.env": "supsafe.sim.env",
    "supsafe.vector_env": "supsafe.sim.vector_env",
    "supsafe.reality": "supsafe.sim.reality",
    "supsafe.render": "supsafe.sim.render",
    "supsafe.wrappers": "supsafe.sim.wrappers",
    "supsafe.td3": "supsafe.rl.td3",
    "supsafe.replay_buffer": "supsafe.rl.replay_buffer",
    "supsafe.checkpoint": "supsafe.rl.checkpoint",
    "supsafe.training": "supsafe.rl.training",
    "supsafe.evaluation": "supsafe.rl.evaluation",
    "supsafe.metrics": "supsafe.rl.metrics",
    "supsafe.realtime": "supsafe.online.driver",
    "supsafe.ros2.conversions": "supsafe.online.messages",
    "supsafe.study": "supsafe.studies.sim",
    "supsafe.study_real": "supsafe.studies.real",
    "supsafe.plots": "supsafe.studies.plots",
}


class _AliasLoader(importlib.abc.Loader):
    """Loads an old name as the module it moved to."""

    def __init__(self, new_name: str) -> None:
        self.new_name = new_name
        self.own_spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} moved to {self.new_name}; the old import path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        module = importlib.import_module(self.new_name)
        self.own_spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # The module is the new one, already executed. The import system has just stamped the
        # alias's spec on it; give it back its own, or its relative imports would resolve against
        # the old name's package (and warn that __package__ != __spec__.parent).
        module.__spec__ = self.own_spec


class _MovedModuleFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        new_name = MOVED_MODULES.get(fullname)
        if new_name is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new_name))


def install() -> None:
    """Answer the old module names (idempotent)."""
    if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _MovedModuleFinder())
