"""Simulation: the vehicle model, the simulator, the gymnasium environments and their wrappers, the
emulated reality gap, rendering."""

import importlib
import warnings

# ``supsafe.sim`` was the simulator module before it became this package; its names keep working
# for one release, with a DeprecationWarning (the module is now supsafe.sim.simulator).
_SIMULATOR_NAMES = ("COLLISION_RULES", "GYM_ANGLE_TABLE", "ReplayResult", "SimSettings", "collision_rule",
                    "make_simulator", "observation_beams", "replay", "start_pose")


def __getattr__(name: str):
    if name not in _SIMULATOR_NAMES:
        raise AttributeError(f"module 'supsafe.sim' has no attribute {name!r}")
    warnings.warn(f"supsafe.sim.{name} moved to supsafe.sim.simulator.{name}; the old path goes in the next release",
                  DeprecationWarning, stacklevel=2)
    value = getattr(importlib.import_module("supsafe.sim.simulator"), name)
    globals()[name] = value  # once per process, like the module aliases of supsafe._compat
    return value
