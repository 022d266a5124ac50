"""Test-lap evaluation: scripted policies on the fake corridor (exact expected metrics), the
supervisor option, summaries, bad input; and pure pursuit as the 'agent' on a shipped map."""

import json

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.evaluation import EvalConfig, LapResult, evaluate_run, run_laps, start_poses, summarise
from supsafe.rl.td3 import TD3, TD3Config
from train_fakes import LAP_LENGTH, FakeCorridorEnv, FakeSupervisor, UnsafeBefore


def _straight(obs):
    return np.array([0.0], np.float32)


def _into_the_wall(obs):
    return np.array([1.0], np.float32)


def test_straight_policy_completes_every_lap_with_exact_metrics():
    env = FakeCorridorEnv()
    laps = run_laps(_straight, env, env.track_map, EvalConfig(laps=4))
    assert [lap.completed for lap in laps] == [True] * 4
    assert [lap.start_s for lap in laps] == pytest.approx([0.0, 5.0, 10.0, 15.0])
    m = summarise(laps, "fake")
    assert m["success_rate"] == 1.0 and m["crashes"] == 0 and m["timeouts"] == 0
    # 0.2 m per 0.1 s step: a 20 m lap takes 100 (or, with float rounding, 101) steps
    assert m["lap_time_s"] == pytest.approx(LAP_LENGTH / env.speed, abs=0.11)
    assert m["distance_m"] == pytest.approx(LAP_LENGTH, abs=0.21)
    assert m["total_curvature"] == pytest.approx(0.0, abs=1e-9)
    assert m["mean_abs_steering"] == 0.0
    assert m["normalised_lap_time"] is None  # not one of the paper's maps
    assert m["interventions_per_lap"] == 0.0


def test_a_policy_that_steers_into_the_wall_crashes_every_lap():
    env = FakeCorridorEnv()
    laps = run_laps(_into_the_wall, env, env.track_map, EvalConfig(laps=3))
    m = summarise(laps, "fake")
    assert m["success_rate"] == 0.0 and m["crashes"] == 3 and m["lap_time_s"] is None
    assert m["mean_abs_steering"] == pytest.approx(0.4)
    assert all(lap.crashed and not lap.timed_out for lap in laps)


def test_with_the_supervisor_the_same_policy_is_kept_safe_and_interventions_are_counted():
    env = FakeCorridorEnv()
    laps = run_laps(_into_the_wall, env, env.track_map, EvalConfig(laps=2, with_supervisor=True),
                    supervisor=FakeSupervisor())
    m = summarise(laps, "fake", with_supervisor=True)
    assert m["crashes"] == 0 and m["success_rate"] == 1.0
    assert m["interventions_per_lap"] > 0
    assert m["with_supervisor"] is True


def test_time_limit_ends_a_lap_as_a_failure():
    env = FakeCorridorEnv(speed=0.5)
    laps = run_laps(_straight, env, env.track_map, EvalConfig(laps=1, time_limit_s=5.0))
    assert laps[0].timed_out and not laps[0].completed
    assert len(laps[0].steering) == 50


def test_a_lap_the_supervisor_stops_for_good_ends_then_not_at_the_time_limit():
    env = FakeCorridorEnv()
    laps = run_laps(lambda obs: np.array([np.nan], np.float32), env, env.track_map,  # no safe action: a stop
                    EvalConfig(laps=1, with_supervisor=True, time_limit_s=30.0), supervisor=FakeSupervisor())
    assert laps[0].timed_out and not laps[0].completed and not laps[0].crashed
    assert laps[0].no_safe_action == len(laps[0].steering) < 10 and laps[0].speeds[-1] == 0.0


def test_a_supervised_lap_from_a_start_without_a_safe_action_starts_further_on():
    env = FakeCorridorEnv()
    laps = run_laps(_straight, env, env.track_map, EvalConfig(laps=2, with_supervisor=True),
                    supervisor=UnsafeBefore(1.0))
    assert laps[0].start_s == pytest.approx(1.0) and laps[0].path[0][0] == pytest.approx(1.0)
    assert laps[1].start_s == pytest.approx(LAP_LENGTH / 2)  # safe where it was
    assert all(lap.completed for lap in laps)


def test_normalised_lap_time_uses_the_papers_mean_lap_time():
    lap = LapResult(start_s=0.0, completed=True, crashed=False, timed_out=False, time_s=86.6 / 2,
                    path=np.array([[0.0, 0.0], [1.0, 0.0]]), steering=np.zeros(3), agent_steering=np.zeros(3))
    m = summarise([lap], "mco")
    assert m["normalised_lap_time"] == pytest.approx(0.5)


def test_start_poses_are_spread_along_the_centerline():
    env = FakeCorridorEnv()
    assert [p[0] for p in start_poses(env.track_map, 2)] == [0.0, 10.0]
    assert [p[0] for p in start_poses(env.track_map, 3, spread=False)] == [0.0, 0.0, 0.0]


def test_a_partial_lap_counts_once_its_fraction_of_the_track_is_driven():
    env = FakeCorridorEnv()
    laps = run_laps(_straight, env, env.track_map, EvalConfig(start_s=(3.0, 41.0), lap_fraction=0.5))
    assert [lap.start_s for lap in laps] == pytest.approx([3.0, 1.0])  # modulo the track's length
    assert all(lap.completed for lap in laps)
    assert [lap.time_s for lap in laps] == pytest.approx([0.5 * LAP_LENGTH / env.speed] * 2, abs=0.11)
    assert all(lap.alone_m >= 0.5 * LAP_LENGTH and lap.first_intervention == -1 for lap in laps)


def test_bad_input():
    with pytest.raises(SupsafeError, match="laps must be a positive integer"):
        EvalConfig(laps=0).validate()
    with pytest.raises(SupsafeError, match="lap_fraction must be in"):
        EvalConfig(lap_fraction=0.0).validate()
    with pytest.raises(SupsafeError, match="start_s must be a non-empty sequence"):
        EvalConfig(start_s=()).validate()
    with pytest.raises(SupsafeError, match="start_s must be a non-empty sequence"):
        EvalConfig(start_s=(1.0, float("nan"))).validate()
    with pytest.raises(SupsafeError, match="no test laps"):
        summarise([])


def test_evaluate_run_errors(tmp_path):
    with pytest.raises(SupsafeError, match="no such run directory"):
        evaluate_run(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SupsafeError, match="not a training run directory"):
        evaluate_run(tmp_path / "empty")


def test_evaluating_the_last_agent_of_a_run_without_selection_is_a_clear_error(tmp_path):
    from supsafe.rl.training import TrainConfig, train
    from supsafe.sim.wrappers import SupervisorWrapper

    cfg = TrainConfig(steps=60, out_dir=str(tmp_path / "run"), progress=False, tensorboard=False,
                      td3=TD3Config(hidden_sizes=(8, 8), learning_starts=20))
    train(cfg, env=SupervisorWrapper(FakeCorridorEnv(), FakeSupervisor()))
    with pytest.raises(SupsafeError, match="no agent_last.pt: the run had no agent selection"):
        evaluate_run(tmp_path / "run", last=True)


def test_a_checkpoint_of_another_observation_size_is_a_clear_error(tmp_path):
    pytest.importorskip("supsafe.sim.env")
    agent = TD3(7, 1, TD3Config(hidden_sizes=(8, 8)))
    path = agent.save(tmp_path / "agent.pt")
    with pytest.raises(SupsafeError, match="observations of size 7"):
        evaluate_run(path, map_name="lab17", laps=1)


def test_pure_pursuit_as_the_agent_completes_laps_on_a_shipped_map():
    pytest.importorskip("supsafe.sim.env")
    from supsafe import _core
    from supsafe.sim.env import F1TenthEnv
    from supsafe.sim.wrappers import true_state
    from supsafe.track.maps import load_map

    track = load_map("lab17", require_centerline=True)
    env = F1TenthEnv(track_map=track)
    pp = _core.PurePursuit(track.centerline)

    def policy(obs):
        s = true_state(env)
        return np.array([pp.steer(s[0], s[1], s[4]) / env.max_steer], np.float32)

    laps = run_laps(policy, env, track, EvalConfig(laps=2))
    m = summarise(laps, track.name)
    assert m["success_rate"] == 1.0 and m["crashes"] == 0
    assert m["lap_time_s"] == pytest.approx(track.centerline.length / env.speed, rel=0.15)
    assert m["distance_m"] == pytest.approx(track.centerline.length, rel=0.1)
    assert 0.0 < m["mean_abs_steering"] < 0.4
    json.dumps(m)  # plain values only


@pytest.mark.slow
def test_cli_evaluate_a_trained_run(tmp_path, capsys, monkeypatch):
    pytest.importorskip("supsafe.sim.env")
    from supsafe.cli.main import main

    monkeypatch.setenv("SUPSAFE_CACHE_DIR", str(tmp_path / "cache"))
    run = tmp_path / "run"
    rc = main(["train", "--map", "lab17", "--steps", "150", "--out", str(run), "--kernel-profile", "paper",
               "--no-progress", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    summary = json.loads(out.strip().splitlines()[-1])
    assert set(summary) >= {"steps", "training_crashes", "interventions", "wall_s"}
    assert summary["steps"] == 150 and summary["training_crashes"] == 0
    from supsafe.rl.training import load_run_config

    saved = load_run_config(run)  # the CLI's defaults: the study's protocol
    assert (saved.update_every, saved.select_every) == (4, 13)
    assert summary["selection"]["rounds"] >= 1 and (run / "agent_last.pt").is_file()
    rc = main(["evaluate", str(run), "--laps", "1", "--last", "--json"])
    assert rc == 0 and (run / "eval-last.json").is_file()
    capsys.readouterr()
    rc = main(["evaluate", str(run), "--laps", "2", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    metrics = json.loads(out.strip().splitlines()[-1])
    for key in ("success_rate", "lap_time_s", "distance_m", "mean_abs_steering", "total_curvature", "crashes"):
        assert key in metrics
    assert metrics["laps"] == 2 and (run / "eval.json").is_file() and (run / "eval_laps.npz").is_file()
    # on another map (the unseen lab17 -> lab65), with the supervisor on: no crash
    rc = main(["evaluate", str(run), "--map", "lab65", "--laps", "1", "--with-supervisor", "--json"])
    metrics = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0 and metrics["crashes"] == 0 and metrics["with_supervisor"] is True
    assert (run / "eval-lab65-supervised.json").is_file()
    # an agent file alone needs --map
    rc = main(["evaluate", str(run / "agent.pt"), "--laps", "1"])
    assert rc != 0 and "give --map" in capsys.readouterr().err
    rc = main(["evaluate", str(run / "agent.pt"), "--map", "lab17", "--laps", "1", "--json"])
    assert rc == 0 and json.loads(capsys.readouterr().out.strip().splitlines()[-1])["laps"] == 1
    rc = main(["evaluate", str(run / "agent.pt"), "--map", "lab17", "--last"])
    assert rc != 0 and "needs a run directory" in capsys.readouterr().err


# ---- validation laps (agent selection during training)


def test_validator_starts_are_fixed_by_the_seed_and_are_not_the_test_starts():
    from supsafe.rl.evaluation import Validator

    env = FakeCorridorEnv()
    a = Validator(env, env.track_map, laps=6, seed=3)
    assert a.starts == Validator(FakeCorridorEnv(), env.track_map, laps=6, seed=3).starts
    assert a.starts != Validator(env, env.track_map, laps=6, seed=4).starts
    assert len(a.starts) == 6 and all(0.0 <= s < LAP_LENGTH for s in a.starts)
    test_starts = {p[0] for p in start_poses(env.track_map, 20)}
    assert not test_starts & set(a.starts)
    with pytest.raises(SupsafeError, match="validation laps must be a positive integer"):
        Validator(env, env.track_map, laps=0)


def test_validator_counts_laps_completed_alone_with_and_without_the_supervisor():
    from supsafe.rl.evaluation import Validator

    env = FakeCorridorEnv()
    alone = Validator(env, env.track_map, laps=3)
    watched = Validator(env, env.track_map, supervisor=FakeSupervisor(), laps=3)
    good = alone.score(_straight)
    assert good == watched.score(_straight)  # never intervened: the same laps
    assert good["clean_laps"] == 3 and good["interventions_per_lap"] == 0 and good["alone_fraction"] == 1.0
    assert good["lap_time_s"] == pytest.approx(0.25 * LAP_LENGTH / env.speed, abs=0.11)  # a quarter lap each
    crash = alone.score(_into_the_wall)
    assert crash["clean_laps"] == 0 and crash["crashes"] == 3 and 0.0 <= crash["alone_fraction"] < 0.5
    kept = watched.score(_into_the_wall)  # the supervisor keeps it on the track, but it never drives alone
    assert kept["clean_laps"] == 0 and kept["crashes"] == 0 and kept["interventions_per_lap"] > 1
    assert kept["alone_fraction"] < 0.5 and kept["lap_time_s"] is None
    assert Validator.rank(good) > Validator.rank(kept) and Validator.rank(good) > Validator.rank(crash)
    fewer = dict(kept, interventions_per_lap=1.0, alone_fraction=0.0)
    assert Validator.rank(fewer) > Validator.rank(kept)  # fewer interventions first, then distance alone


def test_evaluate_run_tests_a_steering_only_agent_at_the_speed_its_run_drove(tmp_path):
    pytest.importorskip("supsafe.sim.env")
    from supsafe.rl.training import TrainConfig
    from supsafe.sim.env import F1TenthEnv

    run = tmp_path / "run"
    run.mkdir()
    # a kernel chosen for a narrow map certifies 1 m/s: training drove at it and wrote it down
    cfg = TrainConfig(map="lab17", speed=1.0, out_dir=str(run))
    (run / "config.json").write_text(json.dumps(cfg.to_dict()), encoding="utf-8")
    obs_dim = int(np.prod(F1TenthEnv("lab17").observation_space.shape))
    TD3(obs_dim, 1, TD3Config(hidden_sizes=(8, 8))).save(run / "agent.pt")
    metrics = evaluate_run(run, laps=1, write=False)["metrics"]
    assert metrics["max_speed_m_s"] == pytest.approx(1.0, abs=0.02)
    with pytest.raises(SupsafeError, match="speed is a steering-only agent's constant speed"):
        TrainConfig(speed=1.0, max_speed=3.0).validate()
    with pytest.raises(SupsafeError, match="speed must be a positive number"):
        TrainConfig(speed=-1.0).validate()
