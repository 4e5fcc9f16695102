"""The replay buffer gives back exactly the transitions it was given, through ring overwrites."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.rl.buffer import ReplayBuffer

SPACE = spaces.Dict(
    {
        "occupancy": spaces.Box(0, 3, (4, 4), np.uint8),
        "depth_line": spaces.Box(0.0, 4.0, (3,), np.float32),
    }
)


def _obs(values: np.ndarray) -> dict[str, np.ndarray]:
    """A batch of observations whose every entry encodes one id per env (``values``)."""
    n = len(values)
    return {
        "occupancy": (values[:, None, None] % 4 * np.ones((n, 4, 4))).astype(np.uint8),
        "depth_line": (values[:, None] * np.ones((n, 3))).astype(np.float32),
    }


def _id(obs_depth_line: np.ndarray) -> np.ndarray:
    return obs_depth_line[..., 0]


def _simulate(num_envs: int, steps: int, done_prob: float, capacity: int, seed: int):
    """Feed the buffer a stream with unique observation ids; return it and every transition as
    (obs id, action, reward, next obs id, terminated), by the row it was stored at."""
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, SPACE, action_dim=2, num_envs=num_envs)
    counter = 0

    def fresh() -> np.ndarray:
        nonlocal counter
        ids = np.arange(counter, counter + num_envs, dtype=np.float64)
        counter += num_envs
        return ids

    current = fresh()
    buf.start(_obs(current))
    truth = {}
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
        rewards = rng.normal(size=num_envs).astype(np.float32)
        done = rng.random(num_envs) < done_prob
        terminated = done & (rng.random(num_envs) < 0.5)
        truncated = done & ~terminated
        nxt = fresh()  # the real next observations (final ones where done)
        reset = fresh()  # the observations returned (reset ones where done)
        returned = np.where(done, reset, nxt)
        finals = {int(e): {k: v[e] for k, v in _obs(nxt).items()} for e in np.flatnonzero(done)}
        rows = buf._pending.copy()
        buf.add(actions, rewards, terminated, truncated, _obs(returned), finals)
        for e in range(num_envs):
            truth[int(rows[e])] = (current[e], actions[e], rewards[e], nxt[e], terminated[e])
        current = returned
    return buf, truth


@settings(max_examples=30, deadline=None)
@given(
    num_envs=st.integers(1, 4),
    steps=st.integers(1, 60),
    done_prob=st.floats(0.0, 0.6),
    capacity_factor=st.integers(8, 40),
    seed=st.integers(0, 2**16),
)
def test_every_sampled_transition_is_one_that_was_added(
    num_envs: int, steps: int, done_prob: float, capacity_factor: int, seed: int
) -> None:
    buf, truth = _simulate(num_envs, steps, done_prob, capacity_factor * num_envs, seed)
    rows = buf.sample_rows(64, np.random.default_rng(seed))
    batch = buf.batch(rows)
    obs_ids = _id(batch["observation"]["observation.depth_line"].numpy())
    next_ids = _id(batch["next_observation"]["observation.depth_line"].numpy())
    for k, row in enumerate(rows):
        obs_id, action, reward, next_id, terminated = truth[int(row)]
        assert obs_ids[k] == obs_id
        assert next_ids[k] == next_id  # the final observation where the episode ended
        np.testing.assert_array_equal(batch["action"][k].numpy(), action)
        assert batch["reward"][k].item() == reward
        assert batch["terminated"][k].item() == float(terminated)
    # Occupancy (uint8) travels with its row too.
    occ = batch["observation"]["observation.occupancy"].numpy()[:, 0, 0]
    np.testing.assert_array_equal(occ, obs_ids % 4)


@settings(max_examples=30, deadline=None)
@given(
    num_envs=st.integers(1, 4),
    steps=st.integers(1, 60),
    done_prob=st.floats(0.0, 0.6),
    capacity_factor=st.integers(8, 40),
    n=st.integers(2, 5),
    seed=st.integers(0, 2**16),
)
def test_n_step_transitions_follow_one_episode_and_stop_where_it_does(
    num_envs: int, steps: int, done_prob: float, capacity_factor: int, n: int, seed: int
) -> None:
    # The reference follows each env's stream by observation ids: a transition's next
    # observation starts the next one unless the episode ended (or that step is in flight).
    buf, truth = _simulate(num_envs, steps, done_prob, capacity_factor * num_envs, seed)
    by_obs = {v[0]: v for v in truth.values()}
    rows = buf.sample_rows(64, np.random.default_rng(seed))
    batch = buf.batch(rows, n_step=n, gamma=0.9)
    next_ids = _id(batch["next_observation"]["observation.depth_line"].numpy())
    for k, row in enumerate(rows):
        _, action, ret, next_id, terminated = truth[int(row)]
        discount = 0.9
        for _ in range(1, n):
            if terminated or next_id not in by_obs:
                break
            _, _, reward, next_id, terminated = by_obs[next_id]
            ret += discount * reward
            discount *= 0.9
        np.testing.assert_array_equal(batch["action"][k].numpy(), action)
        assert batch["reward"][k].item() == pytest.approx(ret, rel=1e-5, abs=1e-5)
        assert batch["discount"][k].item() == pytest.approx(discount, rel=1e-6)
        assert batch["terminated"][k].item() == float(terminated)
        assert next_ids[k] == next_id


def test_one_step_batches_are_the_plain_transitions() -> None:
    buf, _ = _simulate(num_envs=3, steps=40, done_prob=0.2, capacity=96, seed=3)
    rows = buf.sample_rows(32, np.random.default_rng(0))
    plain, one_step = buf.batch(rows), buf.batch(rows, n_step=1, gamma=0.5)
    assert "discount" not in one_step
    for key in ("action", "reward", "terminated"):
        assert plain[key].equal(one_step[key])


def test_ring_overwrite_keeps_only_recent_complete_transitions() -> None:
    buf, truth = _simulate(num_envs=2, steps=200, done_prob=0.1, capacity=32, seed=1)
    assert buf.rows == 32
    assert 0 < buf.size < 32  # final-observation and in-flight rows are not transitions
    batch = buf.sample(256, np.random.default_rng(0))
    newest = max(v[0] for v in truth.values())
    ids = _id(batch["observation"]["observation.depth_line"].numpy())
    # Ids grow by 2 x num_envs per step and 32 rows hold at most 16 steps of 2 envs.
    assert ids.min() > newest - 2 * 2 * 17


def test_save_and_load_round_trip(tmp_path) -> None:
    buf, _ = _simulate(num_envs=3, steps=25, done_prob=0.2, capacity=64, seed=3)
    buf.save(tmp_path / "buf.npz")
    other = ReplayBuffer(64, SPACE, action_dim=2, num_envs=3)
    other.load(tmp_path / "buf.npz")
    for name in ("action", "reward", "terminated", "next_row", "is_start"):
        np.testing.assert_array_equal(getattr(other, name), getattr(buf, name))
    for key in SPACE.spaces:
        np.testing.assert_array_equal(other.obs[key], buf.obs[key])
    rows = buf.sample_rows(16, np.random.default_rng(5))
    np.testing.assert_array_equal(other.sample_rows(16, np.random.default_rng(5)), rows)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(128, SPACE, num_envs=3).load(tmp_path / "buf.npz")


def test_add_episode_keeps_the_last_transition_only_when_terminated() -> None:
    ids = np.arange(5, dtype=np.float64)
    actions = np.zeros((5, 2), np.float32)
    rewards = np.arange(5, dtype=np.float32)
    buf = ReplayBuffer(64, SPACE)
    assert buf.add_episode(_obs(ids), actions, rewards, terminated=False) == 4
    assert buf.add_episode(_obs(ids + 10), actions, rewards, terminated=True) == 5
    batch = buf.batch(np.flatnonzero(buf.is_start))
    obs = _id(batch["observation"]["observation.depth_line"].numpy())
    nxt = _id(batch["next_observation"]["observation.depth_line"].numpy())
    np.testing.assert_array_equal(obs, [0, 1, 2, 3, 10, 11, 12, 13, 14])
    np.testing.assert_array_equal(nxt[:8], [1, 2, 3, 4, 11, 12, 13, 14])
    assert batch["terminated"].tolist() == [0.0] * 8 + [1.0]


def test_misuse_is_rejected() -> None:
    with pytest.raises(ValueError, match="too small"):
        ReplayBuffer(4, SPACE, num_envs=2)
    buf = ReplayBuffer(32, SPACE, num_envs=1)
    with pytest.raises(RuntimeError, match="start"):
        buf.add(
            np.zeros((1, 2)), np.zeros(1), np.zeros(1, bool), np.zeros(1, bool), _obs(np.zeros(1))
        )
    buf.start(_obs(np.zeros(1)))
    with pytest.raises(RuntimeError, match="no complete transition"):
        buf.sample_rows(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="final_obs"):
        buf.add(
            np.zeros((1, 2)), np.zeros(1), np.ones(1, bool), np.zeros(1, bool), _obs(np.ones(1))
        )


def test_memory_of_500k_o4_transitions_fits_this_machine() -> None:
    from uav_lerobot.envs.explore_env import ExploreEnv

    space = ExploreEnv(scene="tiny", observations="O4").observation_space
    per_row = sum(int(np.prod(s.shape)) * np.dtype(s.dtype).itemsize for s in space.spaces.values())
    per_row += 2 * 4 + 4 + 1 + 8 + 1  # action, reward, terminated, next_row, is_start
    assert per_row * 500_000 < 3 * 2**30  # ~2.3 GB of a 24 GB machine
    small = ReplayBuffer(1000, space)
    assert small.nbytes == per_row * 1000
