"""The online trainer: watchdog, deadline fallback, schedules, no lost transition, decisions equal to
the supervisor's, the state estimator. Clocks are simulated: nothing here sleeps."""

import math

import numpy as np
import pytest

from lab17_fixtures import lab17_paper_kernel, lab17_track  # noqa: F401 (fixtures: kernel, track)
from supsafe import _core
from supsafe.errors import SupsafeError
from supsafe.online.car import make_trainer
from supsafe.online.config import OnlineConfig
from supsafe.online.estimator import StateEstimator
from supsafe.online.trainer import OnlineTrainer
from supsafe.rl.td3 import TD3, TD3Config
from supsafe.sim.env import F1TenthEnv


class FakeClock:
    def __init__(self, t=0.0):
        self.t = t

    def __call__(self):
        return self.t


def supervisor_of(kernel, track):
    return _core.Supervisor(kernel, track.centerline)


def make(kernel, track, clock=None, agent=None, **cfg):
    agent = agent or TD3(20, 1, TD3Config.car(learning_starts=0, seed=1))
    config = OnlineConfig(**{"learning_starts": 0, **cfg})
    return OnlineTrainer(agent, supervisor_of(kernel, track), track.centerline, config,
                         clock=clock or FakeClock())


def drive(trainer, env, ticks, *, train=True, interleave=True, obs=None, t0=0.0):
    """Run the loop on the nominal env: true state and observation fed with the tick's stamp."""
    if obs is None:
        obs, _ = env.reset(options={"speed": 2.0})
    t = t0
    for _ in range(ticks):
        trainer.observe_scan(obs, t)
        trainer.observe_state(env.vehicle_state(), t)
        cmd = trainer.tick(now=t)
        if interleave and train:
            trainer.train_until(trainer.clock() + 0.09)
        obs, _, terminated, _, _ = env.step_command(cmd.steer, cmd.speed)
        assert not terminated, "the supervised car crashed"
        t += 0.1
    return obs, t


def test_watchdog_stops_the_car_on_missing_stale_scan_or_pose(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    obs, _ = env.reset(options={"speed": 2.0})
    tr = make(kernel, track)
    # nothing received yet
    cmd = tr.tick(now=0.0)
    assert cmd.source == "watchdog" and cmd.speed == 0.0
    tr.observe_scan(obs, 0.0)
    cmd = tr.tick(now=0.0)
    assert cmd.source == "watchdog" and cmd.speed == 0.0  # a scan but no pose
    tr.observe_state(env.vehicle_state(), 0.0)
    assert tr.tick(now=0.2).source != "watchdog"  # exactly 0.2 s old is still fresh
    assert tr.tick(now=0.25).source == "watchdog"  # both stale
    assert tr.tick(now=0.25).speed == 0.0
    # a fresh scan alone does not help: the pose is stale
    tr.observe_scan(obs, 0.3)
    assert tr.tick(now=0.3).source == "watchdog"
    # a stamp far in the future is a broken clock, not fresh data
    tr.observe_state(env.vehicle_state(), 5.0)
    assert tr.tick(now=0.3).source == "watchdog"
    tr.observe_state(env.vehicle_state(), 0.3)
    assert tr.tick(now=0.3).source in ("agent", "intervened")
    assert tr.watchdog_stops == 6


def test_watchdog_breaks_the_transition_chain(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    obs, _ = env.reset(options={"speed": 2.0})
    tr = make(kernel, track)
    tr.observe_scan(obs, 0.0)
    tr.observe_state(env.vehicle_state(), 0.0)
    tr.tick(now=0.0)  # the agent acts: a transition is pending
    tr.tick(now=0.5)  # stale: the pending transition is dropped, not closed with old data
    tr.observe_scan(obs, 0.6)
    tr.observe_state(env.vehicle_state(), 0.6)
    tr.tick(now=0.6)  # acts again; nothing closed yet
    assert tr.transitions == 0
    tr.tick(now=0.7)
    assert tr.transitions == 1


class SlowAgent:
    """A TD3 whose forward pass takes `delay` seconds on the fake clock."""

    def __init__(self, agent, clock, delay):
        self.agent, self.clock, self.delay = agent, clock, delay
        self.calls = 0

    def __getattr__(self, name):
        return getattr(self.agent, name)

    def act(self, obs, explore=False):
        self.calls += 1
        self.clock.t += self.delay
        return self.agent.act(obs, explore)

    def random_action(self, n=None):
        self.calls += 1
        self.clock.t += self.delay
        return self.agent.random_action(n)


def test_missed_deadline_sends_the_supervisors_safe_action(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    obs, _ = env.reset(options={"pose": track.start_pose, "speed": 2.0})
    clock = FakeClock()
    agent = SlowAgent(TD3(20, 1, TD3Config.car(seed=3)), clock, delay=0.05)
    tr = make(kernel, track, clock=clock, agent=agent, deadline_s=0.02)
    twin = supervisor_of(kernel, track)
    pp = _core.PurePursuit(track.centerline, twin.params.pure_pursuit)
    state = env.vehicle_state()
    tr.observe_scan(obs, 0.0)
    tr.observe_state(state, 0.0)
    cmd = tr.tick(now=0.0)
    assert agent.calls == 1  # it was asked, and was too late
    assert cmd.source == "deadline"
    expected = twin.supervise(state, pp.steer(state[0], state[1], state[4]), 2.0)
    assert (cmd.steer, cmd.speed) == (expected.steer, expected.speed)
    assert math.isnan(cmd.agent_steer)
    assert tr.missed_deadlines == 1
    assert cmd.latency_s == pytest.approx(0.05)
    # A tick that starts past its deadline does not even ask the agent.
    cmd = tr.tick(now=0.1, started=clock() - 0.03)
    assert agent.calls == 1 and cmd.source == "deadline"
    # Deadline ticks store no transition: the agent did not choose what the car did.
    assert tr.transitions == 0 and tr.steps == 0


def test_decisions_equal_the_supervisors_on_the_same_inputs(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    tr = make(kernel, track, updates_per_tick=2)
    drive(tr, env, 120)
    tr.stop()
    log = tr.step_log()
    assert len(log["tick"]) == 120 and tr.missed_deadlines == 0 and tr.watchdog_stops == 0
    twin = supervisor_of(kernel, track)  # sees the same calls in the same order
    for k in range(120):
        state = np.array([log[c][k] for c in ("x", "y", "steer", "speed", "yaw", "yaw_rate", "slip")])
        assert twin.pending_steer == log["pending_steer"][k]
        d = twin.supervise(state, log["agent_steer"][k], 2.0)
        assert (d.steer, d.speed) == (log["applied_steer"][k], log["applied_speed"][k])
        assert bool(d.intervened) == bool(log["intervened"][k])
        assert log["reward"][k] == (-1.0 if d.intervened else 0.0)
    assert log["intervened"].sum() == tr.interventions > 0  # a fresh agent needs correcting


@pytest.mark.parametrize("mode", ["thread", "interleaved", "process"])
def test_continuous_schedule_loses_no_transition(kernel, track, mode):
    env = F1TenthEnv(track_map=track, time_limit=None)
    tr = make(kernel, track, updates_per_tick=3)
    if mode != "interleaved":
        tr.start(mode)
    drive(tr, env, 150, interleave=mode == "interleaved")
    if mode == "process":  # the child needs a moment to start: let it run what is granted
        import time

        limit = time.monotonic() + 60.0
        while tr.pending_updates() and time.monotonic() < limit:
            time.sleep(0.02)
    tr.stop()
    log = tr.step_log()
    n = len(log["tick"])
    assert tr.transitions == n - 1 == tr.stored == len(tr.buffer)
    got = tr.buffer.transitions()
    np.testing.assert_array_equal(got.obs, log["obs"][:-1])
    np.testing.assert_array_equal(got.next_obs, log["obs"][1:])
    np.testing.assert_array_equal(got.action[:, 0], (log["agent_steer"][:-1] / 0.4).astype(np.float32))
    np.testing.assert_array_equal(got.reward[:, 0], log["reward"][:-1])
    np.testing.assert_array_equal(got.terminated[:, 0], log["intervened"][:-1])
    assert tr.updates + tr.dropped_updates + tr.pending_updates() == 3 * n
    assert tr.updates > 0
    # the agent here is the trained one (in process mode its state came back from the child)
    assert tr.agent.updates == tr.updates


def test_paper_schedule_stops_every_20_steps_to_train(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    obs, _ = env.reset(options={"speed": 2.0})
    tr = make(kernel, track, schedule="paper")
    sources, speeds, updates = [], [], []
    t = 0.0
    for _ in range(120):
        tr.observe_scan(obs, t)
        tr.observe_state(env.vehicle_state(), t)
        cmd = tr.tick(now=t)
        tr.train_until(tr.clock() + 0.09)
        sources.append(cmd.source)
        speeds.append(env.vehicle_state()[3])
        updates.append(tr.updates)
        obs, _, terminated, _, _ = env.step_command(cmd.steer, cmd.speed)
        assert not terminated
        t += 0.1
    driving = [s in ("agent", "intervened", "no_safe_action") for s in sources]
    # runs of driving ticks between stops are exactly 20 long
    runs, k = [], 0
    for d in driving:
        if d:
            k += 1
        elif k:
            runs.append(k)
            k = 0
    assert runs[:3] == [20, 20, 20]
    assert tr.training_stops >= 3
    assert tr.updates == 20 * tr.training_stops
    # while stopped the command is speed 0, and driving resumes only once the car stands still
    for k in range(1, len(sources)):
        if sources[k - 1] == "training_stop" and driving[k]:
            assert abs(speeds[k]) <= tr.config.stop_speed
    stop_cmds = [k for k, s in enumerate(sources) if s == "training_stop"]
    assert stop_cmds and all(tr.tick_log()["speed"][k] == 0.0 for k in stop_cmds)
    # every driving step's transition is closed by the next tick (driving or stopped), none lost
    assert tr.transitions == tr.steps - int(driving[-1])
    # the updates of a stop run while the car is stopped: none while it drives
    for k in range(1, len(sources)):
        if driving[k] and driving[k - 1]:
            assert updates[k] == updates[k - 1]


def test_drive_mode_neither_stores_nor_trains(kernel, track):
    env = F1TenthEnv(track_map=track, time_limit=None)
    agent = TD3(20, 1, TD3Config.car(seed=2))
    tr = OnlineTrainer(agent, supervisor_of(kernel, track), track.centerline,
                       OnlineConfig(train=False), clock=FakeClock())
    drive(tr, env, 30, train=False)
    assert tr.buffer is None and tr.transitions == 0 and tr.updates == 0 and tr.steps == 30


def test_a_checkpoint_holds_the_agent_and_every_transition(kernel, track, tmp_path):
    from supsafe.rl.checkpoint import load_checkpoint

    env = F1TenthEnv(track_map=track, time_limit=None)
    tr = make(kernel, track, updates_per_tick=1)
    tr.start()
    drive(tr, env, 30, interleave=False)
    tr.checkpoint(tmp_path / "ckpt.pt")
    tr.stop()
    ck = load_checkpoint(tmp_path / "ckpt.pt")
    assert len(ck.buffer) == 29
    assert ck.extra["online"]["transitions"] == 29
    assert ck.extra["config"]["schedule"] == "continuous"


def test_bad_inputs_raise_and_change_nothing(kernel, track):
    tr = make(kernel, track)
    with pytest.raises(SupsafeError, match="20 values"):
        tr.observe_scan(np.zeros(19), 0.0)
    with pytest.raises(SupsafeError, match="finite"):
        tr.observe_scan(np.full(20, np.nan), 0.0)
    with pytest.raises(SupsafeError, match="7 values"):
        tr.observe_state(np.zeros(6), 0.0)
    with pytest.raises(SupsafeError, match="finite"):
        tr.observe_pose(0.0, math.inf, 0.0, 0.0)
    assert tr.tick(now=0.0).source == "watchdog"  # still nothing received
    with pytest.raises(SupsafeError, match="schedule"):
        OnlineConfig(schedule="sometimes").validate()
    with pytest.raises(SupsafeError, match="deadline_s"):
        OnlineConfig(deadline_s=0.2).validate()
    with pytest.raises(SupsafeError, match="updates_per_tick"):
        OnlineConfig(updates_per_tick=-1).validate()
    with pytest.raises(SupsafeError, match="supervisor"):
        OnlineTrainer(TD3(20, 1), None, track.centerline)


def test_estimator_predicts_a_late_pose_exactly_with_the_true_model():
    vp = _core.VehicleParams()
    car = _core.Vehicle(vp, _core.Integrator.RK4, 0.01, 2)
    car.reset(np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]), 0.0)
    est = StateEstimator(vp, predict=True)
    states = {}
    for i, (steer, speed) in enumerate([(0.1, 2.0), (-0.2, 2.0), (0.3, 1.5), (0.0, 2.0)]):
        est.command(0.1 * i, steer, speed)
        for k in range(10):
            car.step(steer, speed)
            states[10 * i + k + 1] = car.state
    s = states[25]  # measured at 0.25 s, published late
    est.observe(s[0], s[1], s[4], 0.25, speed=s[3], yaw_rate=s[5], slip=s[6], steer=s[2])
    np.testing.assert_allclose(est.state_at(0.35), states[35], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(est.state_at(0.25), s)  # no time passed: the measurement itself
    no_pred = StateEstimator(vp, predict=False)
    no_pred.observe(s[0], s[1], s[4], 0.25, speed=s[3], steer=s[2])
    assert no_pred.state_at(0.35)[0] == s[0]


def test_estimator_steering_and_speed_without_measurements():
    est = StateEstimator(_core.VehicleParams(sv_max=3.2), predict=False)
    est.command(0.0, 0.0, 2.0)
    est.command(1.0, 0.32, 2.0)
    # the command reaches the actuator 0.02 s later and the angle ramps at 3.2 rad/s
    assert est.steer_at(1.02) == 0.0
    assert est.steer_at(1.07) == pytest.approx(0.16)
    assert est.steer_at(2.0) == pytest.approx(0.32)
    est.observe(0.0, 0.0, 0.0, 10.0)
    est.observe(0.3, 0.4, 0.0, 10.1)  # no twist: speed from the pose difference
    assert est.state_at(10.1)[3] == pytest.approx(5.0)
    with pytest.raises(SupsafeError, match="no pose"):
        StateEstimator().state_at(0.0)


def test_make_trainer_uses_the_car_model(kernel, track):
    from supsafe.online.car import car_vehicle_params

    tr = make_trainer(TD3(20, 1), supervisor_of(kernel, track), track, OnlineConfig())
    assert tr.estimator.params.mu == pytest.approx(car_vehicle_params().mu) == pytest.approx(0.523)
    assert tr.estimator.predict


def _stopped_trainer(kernel, track, **cfg):
    """A trainer whose supervisor has no safe action before x = 1 (the car there is stopped for good:
    standing, and the fake certifies one speed)."""
    from train_fakes import UnsafeBefore

    agent = TD3(20, 1, TD3Config.car(learning_starts=0, seed=1))
    return OnlineTrainer(agent, UnsafeBefore(start=1.0), track.centerline, OnlineConfig(learning_starts=0, **cfg),
                         clock=FakeClock(), pure_pursuit_params=_core.PurePursuitParams())


def _tick_at(tr, x, speed, t):
    tr.observe_scan(np.zeros(20, dtype=np.float32), t)
    tr.observe_state(np.array([x, 0.0, 0.0, speed, 0.0, 0.0, 0.0]), t)
    return tr.tick(now=t)


def test_a_car_stopped_for_good_is_told_once_and_its_repeats_are_not_stored(kernel, track):
    tr = _stopped_trainer(kernel, track)
    # braking: no safe action, but still moving -> not yet stopped for good
    assert _tick_at(tr, 0.0, 0.5, 0.0).source == "no_safe_action" and not tr.stopped_for_good
    assert tr.operator_notice() == ""
    for k in range(1, 6):  # standing: stopped for good, said once
        _tick_at(tr, 0.0, 0.0, 0.1 * k)
        assert tr.stopped_for_good
        notice = tr.operator_notice()
        assert ("move the car back onto the track" in notice) == (k == 1), notice
    # the braking step and the first standing step are transitions; the four repeats are not
    _tick_at(tr, 2.0, 0.0, 0.6)  # the operator carried the car on: a safe action again
    assert not tr.stopped_for_good and tr.operator_notice() == "the car drives again after stop 1"
    assert tr.transitions == 2
    s = tr.summary()
    assert s["stops_for_good"] == 1 and s["stopped_ticks"] == 5 and s["no_safe_action"] == 6
    # a second stop is a second event
    _tick_at(tr, 0.0, 0.0, 0.7)
    assert tr.stops_for_good == 2 and "stop 2" in tr.operator_notice()


def test_a_supervisor_with_speed_modes_never_leaves_the_car_stopped_for_good(kernel, track):
    tr = _stopped_trainer(kernel, track)
    tr.supervisor.speed_modes = True
    tr._speed_modes = True  # read once at construction: rebuild as a speed supervisor would be
    for k in range(3):
        _tick_at(tr, 0.0, 0.0, 0.1 * k)
    assert not tr.stopped_for_good and tr.stops_for_good == 0 and tr.operator_notice() == ""
