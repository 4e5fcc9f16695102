"""Episode arrays, room events and grid snapshot strides."""

import numpy as np
import pytest

from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.viz.bench import synthetic_episode
from uav_lerobot.viz.episode import Episode, room_events, room_indices, snapshot_due


def test_room_indices_follow_the_plan() -> None:
    plan = load_scene("tiny")  # office [0, 5] x [0, 4], meeting [5, 9] x [0, 4]
    xy = np.array([[2.5, 2.0], [7.0, 1.0], [5.0, 2.0], [-1.0, 2.0]])
    np.testing.assert_array_equal(room_indices(plan, xy), [0, 1, 0, -1])


def test_room_events_name_the_spawn_room_then_each_new_room_once() -> None:
    plan = load_scene("tiny")
    x = np.array([2.0, 4.0, 6.0, 7.0, 4.0, 6.0])
    pose = np.stack([x, np.full(6, 2.0), np.full(6, 1.2), np.zeros(6)], axis=1)
    events = room_events(plan, pose)
    assert [(e.step, e.text) for e in events] == [
        (0, "started in room office"),
        (2, "entered room meeting"),
    ]


def test_a_spawn_outside_every_room_enters_its_first_room() -> None:
    plan = load_scene("tiny")
    pose = np.array([[-1.0, 2.0, 1.2, 0.0], [1.0, 2.0, 1.2, 0.0]])
    assert [(e.step, e.text) for e in room_events(plan, pose)] == [(1, "entered room office")]


def test_snapshot_stride() -> None:
    assert [k for k in range(10) if snapshot_due(k, 4)] == [0, 4, 8]
    with pytest.raises(ValueError, match=">= 1"):
        snapshot_due(3, 0)


def test_episode_checks_its_array_lengths() -> None:
    good = synthetic_episode(6, scene="tiny", grid_every=2)
    assert good.num_states == 6
    fields = dict(good.__dict__)
    with pytest.raises(ValueError, match="coverage has 5 rows"):
        Episode(**{**fields, "coverage": good.coverage[:5]})
    with pytest.raises(ValueError, match="4 actions"):
        Episode(**{**fields, "actions": good.actions[:4], "rewards": good.rewards[:4]})
    with pytest.raises(ValueError, match="grid snapshots"):
        Episode(**{**fields, "grid_steps": good.grid_steps[:-1]})
