"""ReplayBuffer: storage layout, wrap-around, seeded sampling, persistence, bad input."""

import numpy as np
import pytest

from supsafe.errors import SupsafeError
from supsafe.rl.replay_buffer import ReplayBuffer


def _transition(i: int, obs_dim: int = 3, act_dim: int = 2):
    """A transition whose every field encodes i, so rows can be identified after sampling."""
    return (
        np.full(obs_dim, i, np.float32),
        np.full(act_dim, i + 0.5, np.float32),
        float(-i),
        np.full(obs_dim, i + 1, np.float32),
        i % 3 == 0,
    )


def test_single_adds_are_stored_in_order():
    buf = ReplayBuffer(3, 2, capacity=10, seed=0)
    for i in range(4):
        buf.add(*_transition(i))
    assert len(buf) == 4 and not buf.full
    t = buf.transitions()
    np.testing.assert_array_equal(t.obs[:, 0], [0, 1, 2, 3])
    np.testing.assert_array_equal(t.action[:, 1], [0.5, 1.5, 2.5, 3.5])
    np.testing.assert_array_equal(t.reward[:, 0], [0, -1, -2, -3])
    np.testing.assert_array_equal(t.next_obs[:, 2], [1, 2, 3, 4])
    np.testing.assert_array_equal(t.terminated[:, 0], [1, 0, 0, 1])


def test_wrap_around_keeps_the_newest():
    buf = ReplayBuffer(3, 2, capacity=5, seed=0)
    for i in range(7):
        buf.add(*_transition(i))
    assert len(buf) == 5 and buf.full
    np.testing.assert_array_equal(buf.transitions().obs[:, 0], [2, 3, 4, 5, 6])


def test_batched_add_across_the_boundary_equals_single_adds():
    single = ReplayBuffer(3, 2, capacity=6, seed=0)
    batched = ReplayBuffer(3, 2, capacity=6, seed=0)
    items = [_transition(i) for i in range(10)]
    for it in items:
        single.add(*it)
    stack = [np.stack([it[k] for it in items]) for k in range(5)]
    batched.add(*(s[:4] for s in stack))  # fills 0..3
    batched.add(*(s[4:9] for s in stack))  # wraps: 4, 5 at the end, 6..8 at the start
    batched.add(*(s[9:] for s in stack))
    for a, b in zip(single.transitions(), batched.transitions()):
        np.testing.assert_array_equal(a, b)
    # and identical positions, hence identical samples for the same seed
    np.testing.assert_array_equal(single.sample(50).obs, batched.sample(50).obs)


def test_batch_larger_than_capacity_keeps_the_last_rows():
    buf = ReplayBuffer(3, 2, capacity=4, seed=0)
    items = [_transition(i) for i in range(9)]
    buf.add(*(np.stack([it[k] for it in items]) for k in range(5)))
    np.testing.assert_array_equal(buf.transitions().obs[:, 0], [5, 6, 7, 8])


def test_sampling_is_seeded_and_draws_stored_rows():
    def filled(seed):
        buf = ReplayBuffer(3, 2, capacity=100, seed=seed)
        for i in range(30):
            buf.add(*_transition(i))
        return buf

    a, b, c = filled(7), filled(7), filled(8)
    sa, sb, sc = a.sample(64), b.sample(64), c.sample(64)
    np.testing.assert_array_equal(sa.obs, sb.obs)
    assert not np.array_equal(sa.obs, sc.obs)
    i = sa.obs[:, 0]
    assert set(i.tolist()) <= set(range(30))
    np.testing.assert_array_equal(sa.next_obs[:, 0], i + 1)  # rows are never mixed
    np.testing.assert_array_equal(sa.reward[:, 0], -i)
    np.testing.assert_array_equal(sa.terminated[:, 0], (i % 3 == 0).astype(np.float32))


def test_sample_into_fills_a_caller_array():
    buf = ReplayBuffer(3, 2, capacity=10, seed=1)
    buf.add(*_transition(4))
    out = np.zeros((5, buf.layout.width), np.float32)
    buf.sample_into(out)
    np.testing.assert_array_equal(buf.layout.split(out).obs, np.full((5, 3), 4))


def test_state_dict_round_trip_continues_identically(tmp_path):
    buf = ReplayBuffer(3, 2, capacity=8, seed=3)
    for i in range(11):
        buf.add(*_transition(i))
    buf.sample(5)  # advance the generator: its state must travel too
    copy = ReplayBuffer.from_state_dict(buf.state_dict())
    buf.save(tmp_path / "buffer.npz")
    loaded = ReplayBuffer.load(tmp_path / "buffer.npz")
    for other in (copy, loaded):
        assert len(other) == len(buf) and other.full
    expected = buf.sample(20).obs
    np.testing.assert_array_equal(copy.sample(20).obs, expected)
    np.testing.assert_array_equal(loaded.sample(20).obs, expected)
    for b in (buf, copy, loaded):  # the write pointer travels too
        b.add(*_transition(99))
    np.testing.assert_array_equal(copy.transitions().obs, buf.transitions().obs)
    np.testing.assert_array_equal(loaded.transitions().obs, buf.transitions().obs)


def test_load_state_refuses_other_shapes():
    state = ReplayBuffer(3, 2, capacity=8).state_dict()
    with pytest.raises(SupsafeError, match="obs_dim"):
        ReplayBuffer(4, 2, capacity=8).load_state_dict(state)
    with pytest.raises(SupsafeError, match="capacity"):
        ReplayBuffer(3, 2, capacity=9).load_state_dict(state)
    with pytest.raises(SupsafeError, match="not a supsafe"):
        ReplayBuffer(3, 2, capacity=8).load_state_dict({"rows": []})


def test_load_missing_or_garbage_file(tmp_path):
    with pytest.raises(SupsafeError, match="no file"):
        ReplayBuffer.load(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not an npz")
    with pytest.raises(SupsafeError, match="not a saved replay buffer"):
        ReplayBuffer.load(junk)


@pytest.mark.parametrize(
    "field, value, message",
    [
        (0, np.zeros(4), "obs has shape"),
        (1, np.zeros(3), "action has shape"),
        (3, np.zeros((2, 3)), "next_obs has shape"),
        (2, np.nan, "NaN or infinite"),
        (0, np.array([0.0, np.inf, 0.0]), "NaN or infinite"),
    ],
)
def test_bad_transitions_are_refused_and_store_nothing(field, value, message):
    buf = ReplayBuffer(3, 2, capacity=4, seed=0)
    buf.add(*_transition(1))
    bad = list(_transition(2))
    bad[field] = value
    with pytest.raises(SupsafeError, match=message):
        buf.add(*bad)
    assert len(buf) == 1
    np.testing.assert_array_equal(buf.transitions().obs[:, 0], [1])


@pytest.mark.parametrize("kwargs", [{"obs_dim": 0}, {"act_dim": -1}, {"capacity": 0}, {"capacity": 2.5}])
def test_bad_construction(kwargs):
    args = {"obs_dim": 3, "act_dim": 2, "capacity": 4, **kwargs}
    with pytest.raises(SupsafeError):
        ReplayBuffer(**args)


def test_sampling_an_empty_buffer_is_an_error():
    with pytest.raises(SupsafeError, match="empty"):
        ReplayBuffer(3, 2, capacity=4).sample(2)
