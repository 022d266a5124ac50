"""Online training on a car: the transport-independent trainer, state estimation, the real-time
driver, message conversions."""

import importlib
import warnings

# ``supsafe.online`` was the trainer module before it became this package; its public names keep
# working for one release, with a DeprecationWarning naming the module each now lives in. (Its
# ``gc_clock()`` is not among them: ``supsafe.online.gc_clock`` is now a submodule.)
_OLD_ONLINE_NAMES = {
    "SCHEDULES": "supsafe.online.config",
    "COMMAND_SOURCES": "supsafe.online.config",
    "OnlineConfig": "supsafe.online.config",
    "Command": "supsafe.online.config",
    "StateEstimator": "supsafe.online.estimator",
    "OnlineTrainer": "supsafe.online.trainer",
    "car_vehicle_params": "supsafe.online.car",
    "car_supervisor": "supsafe.online.car",
    "make_trainer": "supsafe.online.car",
}


def __getattr__(name: str):
    module = _OLD_ONLINE_NAMES.get(name)
    if module is None:  # also how ``from supsafe.online import trainer`` falls through to the submodule
        raise AttributeError(f"module 'supsafe.online' has no attribute {name!r}")
    warnings.warn(f"supsafe.online.{name} moved to {module}.{name}; the old path goes in the next release",
                  DeprecationWarning, stacklevel=2)
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once per process, like the module aliases of supsafe._compat
    return value
