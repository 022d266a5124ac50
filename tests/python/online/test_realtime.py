"""The real-time driver's loop on a simulated clock: its per-tick timing records, the lateness
breakdown, bounded records, and the loop tuning (applied, reported, undone). No timing is asserted:
figures come from `supsafe bench online`."""

import gc
import math
import os

import numpy as np
import pytest

from lab17_fixtures import lab17_paper_kernel, lab17_track  # noqa: F401 (fixtures: kernel, track)
from supsafe import _core
from supsafe.errors import SupsafeError
from supsafe.online.bridge import MessageBridge
from supsafe.online.config import OnlineConfig
from supsafe.online.driver import LATE_CAUSES, TIMING_COLUMNS, RealtimeDriver, SimulatedClock, lateness
from supsafe.online.trainer import OnlineTrainer
from supsafe.online.tuning import AppliedTuning, LoopTuning
from supsafe.rl.td3 import TD3, TD3Config
from supsafe.sim.reality import RealityEnv, RealityProfile


def make_driver(kernel, track, mode="interleaved", tuning=None, **cfg):
    clock = SimulatedClock()
    env = RealityEnv(track_map=track, profile=RealityProfile.nominal(), time_limit=None)
    env.reset(seed=0, options={"speed": 2.0})
    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=0))
    trainer = OnlineTrainer(agent, _core.Supervisor(kernel, track.centerline), track.centerline,
                            OnlineConfig(**{"updates_per_tick": 1, **cfg}), clock=clock)
    return RealtimeDriver(env, MessageBridge(trainer), mode=mode, tuning=tuning)


def test_the_driver_records_every_tick_and_splits_its_latency(kernel, track):
    driver = make_driver(kernel, track)
    out = driver.run(max_ticks=40)
    assert out["ticks"] == 40 and not out["crashed"]
    log = driver.timing_log()
    assert set(log) == set(TIMING_COLUMNS) and all(len(v) == 40 for v in log.values())
    # ticks every period, in order; the wait returned at (never before) the tick's time
    np.testing.assert_allclose(np.diff(log["scheduled"]), 0.1, atol=1e-9)
    assert (log["wake"] >= log["scheduled"]).all()
    # the trainer's own records of the same ticks
    ticks = driver.trainer.tick_log()
    np.testing.assert_array_equal(log["latency_s"], ticks["latency_s"])
    np.testing.assert_array_equal(log["cpu_s"], ticks["cpu_s"])
    np.testing.assert_allclose(ticks["latency_s"], ticks["start_delay_s"] + ticks["work_s"], atol=1e-12)
    assert out["late_causes"] == {c: 0 for c in LATE_CAUSES}  # nothing is late on a simulated clock
    assert out["tuning"]["applied"]["gc"] == "manual"
    assert not np.isnan(log["collect_s"]).any()  # manual mode collected after every tick
    assert not np.isnan(log["train_end"]).any()  # interleaved: it trained before every tick


def test_lateness_names_the_largest_share_of_each_late_tick():
    def row(**v):
        base = dict(scheduled=0.0, train_end=math.nan, wake=0.0, emulation_s=0.0, latency_s=0.001,
                    start_delay_s=0.0, work_s=0.001, cpu_s=0.001, gc_s=0.0, collect_s=math.nan)
        base.update(v)
        return [base[c] for c in TIMING_COLUMNS]

    T = np.array([
        row(),                                                                      # on time
        row(wake=0.03, latency_s=0.031, start_delay_s=0.03),                        # woke up late
        row(train_end=0.025, wake=0.025, latency_s=0.026, start_delay_s=0.025),     # an update ran into the tick
        row(latency_s=0.03, work_s=0.03, cpu_s=0.03),                               # the tick's own CPU time
        row(latency_s=0.03, work_s=0.03, cpu_s=0.03, gc_s=0.025),                   # a collection in the tick
        row(latency_s=0.03, work_s=0.03, cpu_s=0.002),                              # off the CPU in the tick
        row(wake=0.001, latency_s=0.03, start_delay_s=0.029, work_s=0.001),         # between wake-up and tick
    ])
    out = lateness(T, 0.02)
    assert out["late_causes"] == {"training_overrun": 1, "late_wake": 1, "before_tick": 1, "tick_gc": 1,
                                  "tick_cpu": 1, "tick_wait": 1}
    assert out["training_overrun_ticks"] == 1
    assert out["late_wake_max_ms"] == pytest.approx(30.0)
    assert lateness(np.zeros((0, len(TIMING_COLUMNS))), 0.02) == {}


def test_records_are_bounded_on_a_long_run(kernel, track):
    driver = make_driver(kernel, track, log_capacity=25)
    out = driver.run(max_ticks=60)
    tr = driver.trainer
    assert out["ticks"] == 60 and tr.ticks == 60
    ticks = tr.tick_log()
    assert len(ticks["tick"]) == 25
    np.testing.assert_array_equal(ticks["tick"], np.arange(35, 60))  # the latest, oldest first
    steps = tr.step_log()
    assert len(steps["tick"]) == 25 and steps["obs"].shape == (25, 20)
    assert (np.diff(steps["tick"]) > 0).all() and steps["tick"][-1] == 59
    assert out["ticks_in_stats"] == 25 and tr.summary()["steps"] == tr.steps == 60  # counters: the whole run
    assert len(driver.timing_log()["scheduled"]) == 25 and driver.trajectory_array().shape == (25, 7)
    # the kept transitions are the ones the buffer holds last
    got = tr.buffer.transitions()
    np.testing.assert_array_equal(got.obs[-24:], steps["obs"][:-1])


def test_tuning_is_applied_reported_and_undone():
    class NoTrainer:
        def background_ids(self):
            return []

    was = gc.isenabled()
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    t = AppliedTuning(LoopTuning(gc="manual", priority=10, lock_memory=False), NoTrainer()).__enter__()
    try:
        assert not gc.isenabled()
        applied = t.applied
        # either it took effect, or it says why not (no permission): never an exception
        assert applied["sched_fifo"] == 10 or applied["sched_fifo_error"]
        if applied["sched_fifo"] == 10:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
    finally:
        t.close()
    assert gc.isenabled() == was
    if policy is not None:
        assert os.sched_getscheduler(0) == policy


def test_a_simulated_clock_asks_nothing_of_the_system(kernel, track):
    driver = make_driver(kernel, track, tuning=LoopTuning(priority=50, lock_memory=True, spin_s=0.01))
    assert driver.tuning.priority is None and not driver.tuning.lock_memory and driver.spin_s == 0.0
    out = driver.run(max_ticks=3)
    assert "sched_fifo" not in out["tuning"]["applied"] and "mlockall" not in out["tuning"]["applied"]


@pytest.mark.parametrize("field, value, match", [
    ("spin_s", -0.001, "spin_s"), ("spin_s", 1.0, "spin_s"), ("gc", "sometimes", "gc"),
    ("priority", 0, "priority"), ("priority", 100, "priority"), ("tick_cpu", -1, "tick_cpu"),
    ("trainer_nice", 20, "trainer_nice"),
])
def test_bad_tuning_raises(kernel, track, field, value, match):
    with pytest.raises(SupsafeError, match=match):
        LoopTuning(**{field: value}).validate()
    with pytest.raises(SupsafeError, match=match):
        make_driver(kernel, track, tuning=LoopTuning(**{field: value}))


def test_the_driver_ends_when_the_supervisor_has_stopped_the_car_for_good(kernel, track):
    """Put down at rest facing the wall beside the track, the car has no safe action: the supervisor
    stops it, nothing moves it again (one certified speed), so the run ends at once rather than
    standing until its limit, and says why."""
    driver = make_driver(kernel, track)
    cl = track.centerline
    x, y = cl.point_at(0.0)
    yaw = cl.heading_at(0.0) + math.pi / 2  # across the track, towards its left wall
    driver.env.reset(options={"pose": (float(x), float(y), float(yaw)), "speed": 0.0})
    out = driver.run(max_ticks=200)
    assert out["stopped_for_good"] and not out["crashed"] and out["ticks"] < 200
    assert out["stops_for_good"] == 1 and driver.trainer.stopped_for_good
    assert "move the car back onto the track" in driver.trainer.operator_notice()
