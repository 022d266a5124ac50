"""The public API: the README's Python example with public names only, every name of ``__all__``,
an ``import supsafe`` that stays light, and the old import paths (deprecated, still working)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import supsafe
from supsafe._compat import MOVED_MODULES


def test_the_readme_example_with_public_names_only(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path))
    from supsafe import SupervisorStatus, get_kernel, load_map, make_supervisor, supervise_action

    track = load_map("lab17")
    kernel, info = get_kernel(track)
    assert not info["cached"] and kernel.stats["safe_states"] > 0
    supervisor = make_supervisor(track, kernel)
    x, y, yaw = track.start_pose
    state = np.array([x, y, 0.0, 2.0, yaw, 0.0, 0.0])  # x, y, steer, speed, yaw, yaw rate, slip
    decision = supervisor.supervise(state, steer=0.0, speed=2.0)
    assert decision.status == SupervisorStatus.SAFE and decision.speed == 2.0
    act = supervise_action(supervisor, state, np.array([0.1], np.float32), max_steer=0.4, speed=2.0)
    assert isinstance(act, supsafe.SupervisedAction) and act.status == "safe" and not act.intervened
    assert act.agent_steer == pytest.approx(0.1) and act.steer == pytest.approx(0.04)
    refused = supervise_action(supervisor, state, [float("nan")], max_steer=0.4, speed=2.0)
    assert refused.status == "invalid_input" and refused.fallback == "stop" and refused.speed == 0.0


def test_every_public_name_resolves():
    assert len(set(supsafe.__all__)) == len(supsafe.__all__)
    for name in supsafe.__all__:
        assert getattr(supsafe, name) is not None, name
    assert set(supsafe.__all__) <= set(dir(supsafe))
    with pytest.raises(AttributeError):
        supsafe.no_such_name  # noqa: B018


def test_import_supsafe_is_light():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    code = ("import sys, supsafe; heavy = [m for m in ('torch', 'matplotlib') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import supsafe imported {out.stdout.strip()}"


@pytest.mark.parametrize("old, new", sorted(MOVED_MODULES.items()))
def test_old_module_paths_work_with_a_deprecation_warning(old, new, monkeypatch):
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {new}"):
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    assert module.__spec__.name == new  # the new module keeps its own spec (its relative imports work)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert importlib.import_module(old) is module  # once per process: the alias is cached


def test_the_old_simulator_names_of_supsafe_sim_work_with_a_deprecation_warning():
    import supsafe.sim
    from supsafe.sim.simulator import SimSettings

    supsafe.sim.__dict__.pop("SimSettings", None)
    with pytest.warns(DeprecationWarning, match="supsafe.sim.simulator.SimSettings"):
        from supsafe.sim import SimSettings as old
    assert old is SimSettings
