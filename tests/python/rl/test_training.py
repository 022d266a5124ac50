"""The training loop: config validation, logs, determinism, run directories, checkpoints and resume
(on the fake corridor env, so these tests do not depend on the simulator), plus a short supervised
run on a shipped map with the real simulator and supervisor."""

import json

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.td3 import TD3, TD3Config
from supsafe.rl.training import LOG_COLUMNS, TrainConfig, load_run_config, read_log, train
from supsafe.sim.wrappers import BaselineReward, SupervisorWrapper
from train_fakes import FakeCorridorEnv, FakeSupervisor

SMALL = TD3Config(hidden_sizes=(16, 16), learning_starts=50, batch_size=32)


def _env(method="supervisor"):
    if method == "supervisor":
        return SupervisorWrapper(FakeCorridorEnv(), FakeSupervisor())
    return BaselineReward(FakeCorridorEnv(), max_episode_steps=200)


def _config(tmp_path=None, name="run", **kw):
    values = dict(steps=400, seed=0, td3=SMALL, progress=False, tensorboard=False, checkpoint_every=100)
    values.update(kw)
    return TrainConfig(out_dir=None if tmp_path is None else str(tmp_path / name), **values)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("method", "ppo", "unknown method 'ppo'"),
        ("steps", 0, "steps must be a positive integer"),
        ("steps", -5, "steps must be a positive integer"),
        ("schedule", "weekly", "unknown schedule"),
        ("log_format", "xml", "unknown log format"),
        ("seed", -1, "seed must be a non-negative integer"),
        ("kernel_profile", "magic", "unknown kernel profile"),
    ],
)
def test_config_rejects_bad_values(field, value, message):
    with pytest.raises(SupsafeError, match=message):
        TrainConfig(**{field: value}).validate()


def test_config_round_trips_through_a_dict():
    cfg = TrainConfig(method="baseline", steps=123, seed=4, schedule="paper", td3=SMALL)
    again = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    with pytest.raises(SupsafeError, match="unknown fields"):
        TrainConfig.from_dict({**cfg.to_dict(), "stpes": 3})


def test_supervised_run_logs_every_step_and_never_crashes(tmp_path):
    summary = train(_config(tmp_path), env=_env())
    assert summary["steps"] == 400 and summary["training_crashes"] == 0
    assert summary["interventions"] > 0
    log = read_log(tmp_path / "run")
    assert tuple(log) == LOG_COLUMNS
    np.testing.assert_array_equal(log["step"], np.arange(400))
    assert log["intervened"].sum() == summary["interventions"]
    assert np.all(log["reward"] == -log["intervened"])  # -1 per intervention, 0 otherwise
    hit = log["intervened"] == 1
    assert np.all(log["terminated"][hit] == 1)
    assert np.any(log["agent_steer"][hit] != log["applied_steer"][hit])
    np.testing.assert_array_equal(log["agent_steer"][~hit], log["applied_steer"][~hit])
    assert set(np.unique(log["status"])) <= {"safe", "intervened", "no_safe_action"}
    # episodes end exactly at interventions
    assert log["episode"][-1] == summary["episodes"] - (1 if log["terminated"][-1] else 0)
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["steps"] == 400 and saved["training_crashes"] == 0
    assert load_run_config(tmp_path / "run").steps == 400
    assert (tmp_path / "run" / "agent.pt").is_file()


def test_same_seed_same_result_other_seed_other_result(tmp_path):
    a = train(_config(tmp_path, "a", log_format="jsonl"), env=_env())
    b = train(_config(tmp_path, "b", log_format="jsonl"), env=_env())
    c = train(_config(tmp_path, "c", seed=1, log_format="jsonl"), env=_env())
    la, lb, lc = (read_log(tmp_path / n) for n in "abc")
    for col in ("agent_steer", "applied_steer", "x", "y"):
        np.testing.assert_array_equal(la[col], lb[col])
    assert not np.array_equal(la["agent_steer"], lc["agent_steer"])
    assert a["agent"].state_dict()["actor"].equal(b["agent"].state_dict()["actor"])
    assert not a["agent"].state_dict()["actor"].equal(c["agent"].state_dict()["actor"])


def test_update_every_spaces_the_updates(tmp_path):
    summary = train(_config(tmp_path, steps=250, update_every=4), env=_env())
    assert summary["updates"] == len([t for t in range(51, 251) if t % 4 == 0])  # after learning_starts (50)
    with pytest.raises(SupsafeError, match="update_every must be a positive integer"):
        TrainConfig(update_every=0).validate()
    with pytest.raises(SupsafeError, match="update_every applies to the every_step schedule"):
        TrainConfig(schedule="paper", update_every=4).validate()


def test_paper_schedule_updates_in_bursts(tmp_path):
    summary = train(_config(tmp_path, schedule="paper", steps=205), env=_env())
    # updates start after learning_starts (50) and come 20 at a time every 20 steps
    assert summary["updates"] == 20 * (200 // 20 - 50 // 20)


def test_old_car_schedule_name_still_works_with_a_deprecation_warning():
    with pytest.warns(DeprecationWarning, match="'car' is now called 'paper'"):
        cfg = TrainConfig(schedule="car").validate()
    assert cfg.schedule == "paper"


def test_baseline_counts_crashes_and_resets(tmp_path):
    env = _env("baseline")
    summary = train(_config(tmp_path, method="baseline", steps=400), env=env)
    log = read_log(tmp_path / "run")
    assert summary["training_crashes"] == int(log["collision"].sum()) == env.crashes
    assert summary["training_crashes"] > 0  # random steering in a 2 m corridor does crash
    assert np.all(log["reward"][log["collision"] == 1] == -1.0)


def test_existing_output_directory_is_refused_unless_force(tmp_path):
    train(_config(tmp_path, steps=60), env=_env())
    with pytest.raises(SupsafeError, match="exists"):
        train(_config(tmp_path, steps=60), env=_env())
    summary = train(_config(tmp_path, steps=70), env=_env(), force=True)
    assert summary["steps"] == 70 and len(read_log(tmp_path / "run")["step"]) == 70
    (tmp_path / "run" / "notes.txt").write_text("mine")
    with pytest.raises(SupsafeError, match="only replaces a previous run"):
        train(_config(tmp_path, steps=60), env=_env(), force=True)
    assert (tmp_path / "run" / "notes.txt").read_text() == "mine"


class _Interrupt(Exception):
    pass


def _interrupt_at(step):
    def callback(t, info):
        if t == step:
            raise _Interrupt()

    return callback


@pytest.mark.parametrize("method", ["supervisor", "baseline"])
def test_interrupted_run_resumes_without_losing_or_duplicating_steps(tmp_path, method):
    full = train(_config(tmp_path, "full", method=method), env=_env(method))
    with pytest.raises(_Interrupt):
        train(_config(tmp_path, "cut", method=method), env=_env(method), callback=_interrupt_at(257))
    partial = read_log(tmp_path / "cut")
    assert len(partial["step"]) <= 300  # at most the last checkpoint (step 200) plus unflushed rows
    resumed = train(_config(tmp_path, "cut", method=method), env=_env(method), resume=True)
    log, ref = read_log(tmp_path / "cut"), read_log(tmp_path / "full")
    np.testing.assert_array_equal(log["step"], np.arange(400))
    for col in LOG_COLUMNS:
        if col != "status":
            np.testing.assert_array_equal(log[col], ref[col], err_msg=col)
    for key in ("steps", "training_crashes", "interventions", "episodes", "updates"):
        assert resumed[key] == full[key], key
    assert resumed["agent"].state_dict()["actor"].equal(full["agent"].state_dict()["actor"])


def test_resume_checks_and_extends(tmp_path):
    with pytest.raises(SupsafeError, match="nothing to resume"):
        train(_config(tmp_path), env=_env(), resume=True)
    train(_config(tmp_path, steps=150), env=_env())
    with pytest.raises(SupsafeError, match="seed=0"):
        train(_config(tmp_path, steps=300, seed=2), env=_env(), resume=True)
    summary = train(_config(tmp_path, steps=300), env=_env(), resume=True)
    assert summary["steps"] == 300
    np.testing.assert_array_equal(read_log(tmp_path / "run")["step"], np.arange(300))


def test_resume_with_another_observation_size_is_a_clear_error(tmp_path):
    class Wider(FakeCorridorEnv):
        def __init__(self):
            super().__init__()
            import gymnasium as gym

            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)

    with pytest.raises(_Interrupt):
        train(_config(tmp_path), env=_env(), callback=_interrupt_at(150))
    with pytest.raises(SupsafeError, match="observations of size 3"):
        train(_config(tmp_path), env=SupervisorWrapper(Wider(), FakeSupervisor()), resume=True)


@pytest.mark.slow
def test_short_supervised_run_on_a_shipped_map_never_crashes(tmp_path):
    pytest.importorskip("supsafe.sim.env")
    cfg = TrainConfig(map="lab17", steps=600, seed=0, out_dir=str(tmp_path / "lab"), progress=False,
                      tensorboard=False, kernel_cache_dir=str(tmp_path / "kernels"))
    summary = train(cfg)
    assert summary["steps"] == 600
    assert summary["training_crashes"] == 0
    assert summary["interventions"] > 0
    log = read_log(tmp_path / "lab")
    assert log["collision"].sum() == 0


# ---- the CLI's bad-input paths (one line on stderr, non-zero exit, nothing written)


def _cli(capsys, *argv):
    from supsafe.cli.main import main

    rc = main(list(argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--map", "nowhere"], "unknown map 'nowhere'"),
        (["--method", "ppo"], "unknown method 'ppo'"),
        (["--steps", "0"], "--steps must be a positive integer"),
        (["--steps", "-3"], "--steps must be a positive integer"),
        (["--steps", "many"], "--steps must be an integer"),
        (["--resume", "--force"], "either --resume or --force"),
    ],
)
def test_cli_train_bad_input_is_one_line(tmp_path, capsys, args, message):
    rc, out, err = _cli(capsys, "train", "--out", str(tmp_path / "r"), *args)
    assert rc != 0 and message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_cli_unknown_map_lists_the_shipped_maps(tmp_path, capsys):
    rc, _, err = _cli(capsys, "train", "--out", str(tmp_path / "r"), "--map", "nowhere")
    assert "lab65" in err and "lab17" in err


def test_cli_train_refuses_an_existing_directory(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.json").write_text("{}")
    rc, _, err = _cli(capsys, "train", "--out", str(tmp_path / "r"), "--steps", "10")
    assert rc != 0 and "exists" in err and "--force" in err
    assert (tmp_path / "r" / "config.json").read_text() == "{}"


def test_cli_resume_of_a_directory_that_is_not_a_run(tmp_path, capsys):
    rc, _, err = _cli(capsys, "train", "--out", str(tmp_path / "r"), "--resume")
    assert rc != 0 and "not a training run directory" in err


@pytest.mark.slow
@pytest.mark.parametrize("method", ["supervisor", "baseline"])
def test_resume_on_the_real_simulator_continues_exactly(tmp_path, monkeypatch, method):
    pytest.importorskip("supsafe.sim.env")
    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "kernels"))
    kw = dict(map="lab17", method=method, kernel_profile="paper", steps=300, checkpoint_every=100)
    full = train(_config(tmp_path, "full", **kw))
    with pytest.raises(_Interrupt):
        train(_config(tmp_path, "cut", **kw), callback=_interrupt_at(230))
    resumed = train(_config(tmp_path, "cut", **kw), resume=True)
    log, ref = read_log(tmp_path / "cut"), read_log(tmp_path / "full")
    np.testing.assert_array_equal(log["step"], np.arange(300))
    for col in ("agent_steer", "applied_steer", "x", "y", "yaw", "reward", "progress"):
        np.testing.assert_array_equal(log[col], ref[col], err_msg=col)
    assert resumed["training_crashes"] == full["training_crashes"]
    if method == "supervisor":
        assert full["training_crashes"] == 0


def test_cli_resume_refuses_another_method(tmp_path, capsys):
    train(_config(tmp_path, steps=60), env=_env())
    rc, _, err = _cli(capsys, "train", "--out", str(tmp_path / "run"), "--resume", "--method", "baseline")
    assert rc != 0 and "method='supervisor'" in err


# ---- agent selection


class _ScriptedValidator:
    """Hands out prepared scores in order (to test which candidate the loop keeps)."""

    with_supervisor = True

    def __init__(self, clean):
        self.clean = list(clean)
        self.calls = 0

    def score(self, policy):
        policy(np.zeros(3, np.float32))  # the candidate is a working policy
        c = self.clean[self.calls]
        self.calls += 1
        return {"laps": 4, "clean_laps": c, "interventions_per_lap": float(4 - c), "alone_fraction": c / 4,
                "crashes": 0, "lap_time_s": None}

    rank = staticmethod(lambda s: (s["clean_laps"], -s["interventions_per_lap"], s["alone_fraction"]))


def _validator(supervised=True, laps=3):
    from supsafe.rl.evaluation import Validator

    base = FakeCorridorEnv()
    return Validator(base, base.track_map, FakeSupervisor() if supervised else None, laps=laps, seed=0)


def test_selection_keeps_the_best_candidate_and_the_last_agent(tmp_path):
    # rounds at steps 100, 200, 300, 400 (online, target each); the best is round 2's target
    scripted = _ScriptedValidator([0, 1, 2, 4, 1, 1, 3, 0])
    summary = train(_config(tmp_path, select_every=100, select_laps=4), env=_env(), validator=scripted)
    assert scripted.calls == 8
    sel = summary["selection"]
    assert (sel["step"], sel["actor"], sel["rounds"]) == (200, "target", 4)
    assert sel["score"]["clean_laps"] == 4 and sel["with_supervisor"] is True
    assert [(e["step"], e["actor"]) for e in summary["selection_history"][:2]] == [(100, "online"), (100, "target")]
    run = tmp_path / "run"
    chosen, last = TD3.load(run / "agent.pt"), TD3.load(run / "agent_last.pt")
    assert chosen.state_dict()["actor"].equal(summary["agent"].state_dict()["actor"])
    assert last.state_dict()["actor"].equal(summary["last_agent"].state_dict()["actor"])
    assert not chosen.state_dict()["actor"].equal(last.state_dict()["actor"])
    saved = json.loads((run / "summary.json").read_text())
    assert saved["selection"]["step"] == 200 and len(saved["selection_history"]) == 8


def test_selection_ties_go_to_the_later_snapshot_then_the_target_actor(tmp_path):
    summary = train(_config(tmp_path, select_every=100), env=_env(), validator=_ScriptedValidator([3] * 8))
    assert (summary["selection"]["step"], summary["selection"]["actor"]) == (400, "target")
    expected = summary["last_agent"].with_actor("target").state_dict()["actor"]
    assert summary["agent"].state_dict()["actor"].equal(expected)


def test_selection_with_real_validation_laps_leaves_training_unchanged(tmp_path):
    plain = train(_config(tmp_path, "plain"), env=_env())
    selected = train(_config(tmp_path, "sel", select_every=150, select_laps=2), env=_env(),
                     validator=_validator(laps=2))
    a, b = read_log(tmp_path / "plain"), read_log(tmp_path / "sel")
    for col in ("agent_steer", "applied_steer", "x", "y", "reward"):
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)  # validation drives its own car
    assert plain["agent"].state_dict()["actor"].equal(selected["last_agent"].state_dict()["actor"])
    steps = [e["step"] for e in selected["selection_history"]]
    assert steps == [150, 150, 300, 300, 400, 400]  # every 150 steps after learning starts, and the end
    assert all(e["laps"] == 2 and e["crashes"] == 0 for e in selected["selection_history"])
    assert plain["selection"] is None and not (tmp_path / "plain" / "agent_last.pt").exists()


def test_baseline_selection_validates_without_the_supervisor(tmp_path):
    v = _validator(supervised=False, laps=2)
    summary = train(_config(tmp_path, method="baseline", select_every=200), env=_env("baseline"), validator=v)
    assert summary["selection"]["rounds"] == 2
    assert all(e["interventions_per_lap"] == 0 for e in summary["selection_history"])
    assert TrainConfig(method="baseline").validates_with_supervisor is False
    assert TrainConfig(method="supervisor").validates_with_supervisor is True
    assert TrainConfig(method="baseline", select_with_supervisor=True).validates_with_supervisor is True


def test_selection_needs_a_validator_with_a_given_env_and_checks_its_fields(tmp_path):
    with pytest.raises(SupsafeError, match="needs a validator"):
        train(_config(tmp_path, select_every=100), env=_env())
    assert not (tmp_path / "run").exists()
    with pytest.raises(SupsafeError, match="select_every must be a non-negative integer"):
        TrainConfig(select_every=-1).validate()
    with pytest.raises(SupsafeError, match="select_laps must be a positive integer"):
        TrainConfig(select_laps=0).validate()


def test_exploration_noise_schedule_is_linear_to_its_final_value():
    paper = TrainConfig(steps=101)
    assert paper.exploration_noise_at(0) == paper.exploration_noise_at(100) == 0.1  # the paper: constant
    falling = TrainConfig(steps=101, exploration_noise_final=0.0)
    assert [falling.exploration_noise_at(t) for t in (0, 50, 100)] == pytest.approx([0.1, 0.05, 0.0])
    with pytest.raises(SupsafeError, match="exploration_noise_final must be None or a non-negative number"):
        TrainConfig(exploration_noise_final=-0.1).validate()


def test_training_explores_with_the_scheduled_noise(tmp_path, monkeypatch):
    seen = []
    original = TD3.act

    def spy(self, obs, explore=False, noise=None):
        if explore:
            seen.append(noise)
        return original(self, obs, explore, noise)

    monkeypatch.setattr(TD3, "act", spy)
    train(_config(tmp_path, steps=150, exploration_noise_final=0.02), env=_env())
    assert len(seen) == 100  # after the 50 random warm-up steps
    assert seen[0] == pytest.approx(0.1 - 0.08 * 50 / 149) and seen[-1] == pytest.approx(0.02)
    assert all(a > b for a, b in zip(seen, seen[1:]))


def test_interrupted_run_with_selection_resumes_to_the_same_choice(tmp_path):
    kw = dict(select_every=100, select_laps=2)
    full = train(_config(tmp_path, "full", **kw), env=_env(), validator=_validator(laps=2))
    with pytest.raises(_Interrupt):
        train(_config(tmp_path, "cut", **kw), env=_env(), validator=_validator(laps=2), callback=_interrupt_at(257))
    resumed = train(_config(tmp_path, "cut", **kw), env=_env(), validator=_validator(laps=2), resume=True)
    assert resumed["selection_history"] == full["selection_history"]
    assert resumed["selection"]["step"] == full["selection"]["step"]
    assert resumed["agent"].state_dict()["actor"].equal(full["agent"].state_dict()["actor"])
