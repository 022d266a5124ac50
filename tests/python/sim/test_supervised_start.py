"""A supervised run on the room (supsafe.track.narrow.square_room), whose extracted centerline starts
in a square corner: the start itself has no safe action at the kernel's speed, so the supervisor
would stop the car there for good (this is how a user met it: `supsafe train --extract-centerline` on
such a map trained 3,000 steps of a car standing at the start). The wrapper moves the start forward
to a safe pose instead, and the run drives at, and is tested at, the kernel's speed (not the
environment's 2 m/s)."""

import json

import numpy as np
import pytest

from supsafe.rl.train_config import TrainConfig
from supsafe.rl.training import make_training_env, make_validator
from supsafe.safety.kernel import build_kernel, kernel_params
from supsafe.safety.safe_start import has_safe_action
from supsafe.safety.supervisor import make_supervisor
from supsafe.sim.wrappers import true_state
from supsafe.track.generator import write_track
from supsafe.track.maps import load_map
from supsafe.track.narrow import make_narrow_track


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    yaml = write_track(make_narrow_track("room-1.2"), tmp_path_factory.mktemp("room") / "room")[0]
    track = load_map(yaml, require_centerline=True)
    kernel = build_kernel(track, params=kernel_params("robust", speed=1.0, modes=13), threads=2)
    return track, kernel


def test_the_start_moves_to_a_safe_pose_and_the_car_drives_on(room):
    track, kernel = room
    x, y, yaw = track.start_pose
    assert not has_safe_action(make_supervisor(track, kernel), (x, y, yaw), 1.0), "the case needs an unsafe start"
    config = TrainConfig(map=str(track.yaml_path), tensorboard=False, progress=False)
    env, supervisor = make_training_env(config, track, supervisor=make_supervisor(track, kernel))
    assert config.speed == pytest.approx(1.0)  # the kernel's, which the run drives and is tested at
    obs, info = env.reset(seed=0)
    assert 0.0 < info["start_shift"] < 2.0
    s = true_state(env)
    assert s[3] == pytest.approx(1.0) and has_safe_action(supervisor, (s[0], s[1], s[4]), 1.0)
    rng = np.random.default_rng(0)
    stops = crashes = 0
    for _ in range(400):  # 40 s at 1 m/s: two laps of random steering
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        stops += bool(info.get("stopped"))
        crashes += bool(info["collision"])
        if terminated:
            env.reset()
    assert crashes == 0 and stops == 0
    assert env.get_wrapper_attr("speed") == pytest.approx(1.0)
    # the validation laps drive at that speed too
    validator = make_validator(config, track, kernel)
    assert validator is not None and validator.env.speed == pytest.approx(1.0)
    assert json.loads(json.dumps(config.to_dict()))["speed"] == pytest.approx(1.0)


def test_a_run_speed_other_than_the_kernels_is_refused(room):
    from supsafe.errors import SupsafeError

    track, kernel = room
    config = TrainConfig(map=str(track.yaml_path), speed=2.0, tensorboard=False, progress=False)
    with pytest.raises(SupsafeError, match="speed 2 m/s: the supervisor's kernel certifies 1 m/s only"):
        make_training_env(config, track, supervisor=make_supervisor(track, kernel))
