"""The 0.1 names of the flat ``supsafe.online`` module, kept for one release with a DeprecationWarning."""

from __future__ import annotations

import importlib
import warnings

import pytest

import supsafe.online

OLD_NAMES = {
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


@pytest.mark.parametrize("name, module", sorted(OLD_NAMES.items()))
def test_old_online_names_work_with_a_deprecation_warning(name, module, monkeypatch):
    monkeypatch.delitem(supsafe.online.__dict__, name, raising=False)  # not yet cached by an earlier test
    with pytest.warns(DeprecationWarning, match=f"supsafe.online.{name} moved to {module}.{name}"):
        old = getattr(supsafe.online, name)
    assert old is getattr(importlib.import_module(module), name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert getattr(supsafe.online, name) is old  # once per process: the name is cached


def test_the_0_1_import_statement_works(monkeypatch):
    from supsafe.online.trainer import OnlineTrainer

    monkeypatch.delitem(supsafe.online.__dict__, "OnlineTrainer", raising=False)
    with pytest.warns(DeprecationWarning, match="supsafe.online.trainer.OnlineTrainer"):
        from supsafe.online import OnlineTrainer as old
    assert old is OnlineTrainer


def test_submodules_and_unknown_names_are_not_redirected():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from supsafe.online import messages
    assert messages is importlib.import_module("supsafe.online.messages")
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        supsafe.online.no_such_name  # noqa: B018
