"""--log-format mcap: a supervised run on lab17 recorded as a ROS 2 bag, read back with the mcap
reader's ROS 2 decoder and with rosbags; every step's scan, pose, command and decision present, the
counts the run's own log and summary's; a resumed run's bag is the uninterrupted run's; the test
laps' bag; and `bag check` on the recording reproduces the run's interventions exactly."""

import collections
import json

import numpy as np
import pytest
import yaml

pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")
pytest.importorskip("torch")

from supsafe.logs.bag_check import check_bag  # noqa: E402
from supsafe.logs.mcap_step_log import read_bag_log  # noqa: E402
from supsafe.rl.evaluation import evaluate_run  # noqa: E402
from supsafe.rl.td3 import TD3Config  # noqa: E402
from supsafe.rl.training import LOG_COLUMNS, TrainConfig, read_log, train  # noqa: E402
from supsafe.safety.kernel_cache import get_kernel  # noqa: E402
from supsafe.safety.supervisor import make_supervisor  # noqa: E402
from supsafe.track.maps import load_map  # noqa: E402

STEPS = 300
SMALL = TD3Config(hidden_sizes=(16, 16), learning_starts=50, batch_size=32, torch_threads=1)
STEP_TOPICS = ("/scan", "/odom", "/drive", "/supsafe/decision")


class _Interrupt(Exception):
    pass


def _config(root, name, fmt, **kw):
    return TrainConfig(map="lab17", kernel_profile="paper", steps=STEPS, seed=3, td3=SMALL, progress=False,
                       tensorboard=False, checkpoint_every=100, select_every=0, log_format=fmt,
                       out_dir=str(root / name), kernel_cache_dir=str(root / "kernels"), **kw)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("mcap_runs")
    mcap = train(_config(root, "mcap", "mcap"))
    csv = train(_config(root, "csv", "csv"))
    return root, mcap, csv


def _decoded(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = collections.defaultdict(list)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out[channel.topic].append((schema.name, message.sequence, message.log_time, decoded))
    return out


def test_every_step_is_in_the_bag_with_ros2_schemas(runs):
    root, summary, _ = runs
    topics = _decoded(root / "mcap" / "log.mcap")
    types = {t: {m[0] for m in msgs} for t, msgs in topics.items()}
    assert types == {"/scan": {"sensor_msgs/msg/LaserScan"}, "/odom": {"nav_msgs/msg/Odometry"},
                     "/drive": {"ackermann_msgs/msg/AckermannDriveStamped"},
                     "/supsafe/decision": {"supsafe_msgs/msg/Decision"},
                     "/supsafe/events": {"supsafe_msgs/msg/TrainingEvent"}}
    for topic in STEP_TOPICS:  # one message per step, each step once, on the simulated clock
        assert [m[1] for m in topics[topic]] == list(range(STEPS)), topic
        assert [m[2] for m in topics[topic]] == [round(k * 0.1 * 1e9) for k in range(STEPS)], topic
    scan = topics["/scan"][0][3]
    assert len(scan.ranges) == 1080 and scan.range_max == 30.0
    d = [m[3] for m in topics["/supsafe/decision"]]
    drive = [m[3] for m in topics["/drive"]]
    assert sum(x.intervened for x in d) == summary["interventions"] > 0
    np.testing.assert_allclose([x.drive.steering_angle for x in drive], [x.applied_steer for x in d], atol=1e-6)
    odom = topics["/odom"][5][3]
    assert odom.pose.pose.position.x == d[5].state[0] and odom.header.frame_id == "map"
    events = collections.Counter()
    for _, _, _, e in topics["/supsafe/events"]:
        events[e.kind] += e.count
    assert events["update"] == summary["updates"]
    assert events["intervention"] == summary["interventions"]
    assert events["episode_end"] == summary["episodes"]
    assert events["lap"] == summary["laps"]


def test_the_bag_holds_the_runs_own_log(runs):
    root, summary, csv_summary = runs
    bag, csv = read_log(root / "mcap"), read_log(root / "csv")
    assert summary["interventions"] == csv_summary["interventions"]  # the same run: logging changes nothing
    for c in LOG_COLUMNS:
        if c == "status":
            np.testing.assert_array_equal(bag[c], csv[c])
        else:
            np.testing.assert_allclose(bag[c], csv[c], atol=1e-6, err_msg=c)


def test_the_run_directory_is_a_rosbag2_bag(runs):
    from rosbags.highlevel import AnyReader

    root, summary, _ = runs
    meta = yaml.safe_load((root / "mcap" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 5 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["log.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert all(counts[t] == STEPS for t in STEP_TOPICS)
    with AnyReader([root / "mcap"]) as reader:  # rosbags' own typestore from the bag's definitions
        assert {c.topic: c.msgcount for c in reader.connections} == counts


def test_bag_check_reproduces_the_runs_interventions_exactly(runs, tmp_path, capsys):
    from supsafe.cli.main import main

    root, summary, _ = runs
    png = tmp_path / "check.png"
    assert main(["bag", "check", str(root / "mcap"), "-o", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["method"] == "decisions" and out["commands"] == STEPS
    assert out["interventions"] == out["recorded_interventions"] == summary["interventions"]
    assert out["status_matches"] == STEPS
    log = read_log(root / "mcap")
    np.testing.assert_allclose(out["intervention_times_s"], log["step"][log["intervened"] == 1] * 0.1, atol=1e-9)
    assert png.stat().st_size > 0


def test_a_resumed_runs_bag_is_the_uninterrupted_runs(runs):
    root, _, _ = runs

    def stop(step, info):
        if step == 229:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        train(_config(root, "cut", "mcap"), callback=stop)
    train(_config(root, "cut", "mcap"), resume=True)
    cut, full = read_bag_log(root / "cut", LOG_COLUMNS), read_bag_log(root / "mcap", LOG_COLUMNS)
    np.testing.assert_array_equal(cut["step"], np.arange(STEPS))
    for c in ("agent_steer", "applied_steer", "x", "y", "yaw", "intervened"):
        np.testing.assert_array_equal(cut[c], full[c], err_msg=c)
    topics = _decoded(root / "cut" / "log.mcap")
    for topic in STEP_TOPICS:
        assert [m[1] for m in topics[topic]] == list(range(STEPS)), topic


def test_evaluation_records_its_laps_and_the_check_replays_them(runs):
    root, _, _ = runs
    result = evaluate_run(root / "mcap", laps=2, with_supervisor=True, log_format="mcap")
    bag = root / "mcap" / "eval-supervised_bag"
    track = load_map("lab17")
    kernel, _ = get_kernel(track, profile="paper", cache_dir=root / "kernels")
    check = check_bag(bag, make_supervisor(track, kernel), kernel).summary()
    steps = sum(len(lap.steering) for lap in result["laps"])
    assert check["commands"] == steps == check["status_matches"]
    assert check["interventions"] == sum(lap.interventions for lap in result["laps"])
