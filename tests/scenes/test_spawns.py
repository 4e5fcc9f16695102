"""Spawn clearance, training spawns and evaluation starts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_lerobot.scenes.catalog import TRAIN_SCENES, load_scene
from uav_lerobot.scenes.schema import Furniture, Rect, Space, Wall, parse_floor_plan
from uav_lerobot.scenes.spawns import (
    SPAWN_CLEARANCE,
    TrainingSpawnSampler,
    evaluation_start,
    evaluation_start_indices,
    nearest_obstacle,
    required_distance,
    sample_training_spawn,
    spawn_area,
    spawn_clearance_mask,
    spawn_clearance_ok,
    spawn_spaces,
)
from uav_lerobot.sim.spec import DEFAULT_DRONE


@pytest.fixture
def tiny(tiny_data: dict):
    return parse_floor_plan(tiny_data, "tiny.yaml")


def test_required_distance_is_circumradius_plus_clearance() -> None:
    assert required_distance() == pytest.approx(DEFAULT_DRONE.circumradius + 0.3)
    assert DEFAULT_DRONE.circumradius == pytest.approx(0.389, abs=1e-3)
    assert SPAWN_CLEARANCE == 0.3


def test_clearance_is_measured_from_the_wall_face(tiny) -> None:
    face = tiny.wall_thickness / 2  # the office's west wall is centred on x = 0
    edge = face + required_distance()
    assert spawn_clearance_ok(tiny, edge + 0.005, 2.5)
    assert not spawn_clearance_ok(tiny, edge - 0.005, 2.5)
    assert nearest_obstacle(tiny, edge, 2.5)[0] == pytest.approx(required_distance())


def test_points_inside_obstacles_or_outside_spaces_are_invalid(tiny) -> None:
    assert spawn_clearance_ok(tiny, 2.5, 2.5)
    assert not spawn_clearance_ok(tiny, 0.0, 2.5)  # inside a wall
    assert not spawn_clearance_ok(tiny, 20.0, 2.5)  # outside every space
    dist, name = nearest_obstacle(tiny, 1.0, 0.8)  # on the desk
    assert dist < 0 and name == "furniture_desk"


def test_low_furniture_counts(tiny) -> None:
    # The desk is 0.75 m tall (the drone flies over it) but still blocks spawns next to it.
    desk = tiny.furniture[0].rect
    assert not spawn_clearance_ok(tiny, desk.center[0], desk.y1 + 0.5)
    assert spawn_clearance_ok(tiny, desk.center[0], desk.y1 + required_distance() + 0.01)


def test_door_jambs_count_as_walls(tiny) -> None:
    dist, name = nearest_obstacle(tiny, 5.0, 2.0)
    assert name.startswith("door_d_office_meeting_jamb")
    assert dist == pytest.approx(tiny.doors[0].width / 2)
    assert not spawn_clearance_ok(tiny, 5.0, 2.0)


def test_partition_walls_count(tiny) -> None:
    assert spawn_clearance_ok(tiny, 2.5, 2.5)
    walled = dataclasses.replace(tiny, walls=(Wall("screen", (2.5, 2.0), (4.0, 2.0)),))
    assert not spawn_clearance_ok(walled, 2.5, 2.5)
    assert nearest_obstacle(walled, 2.5, 2.5)[1] == "partition_screen"


def test_mask_matches_scalar_check(tiny) -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform((-1, -1), (10, 5), size=(300, 2))
    mask = spawn_clearance_mask(tiny, xy)
    assert mask.any() and not mask.all()
    assert list(mask) == [spawn_clearance_ok(tiny, x, y) for x, y in xy]


def test_training_spawns_are_valid_deterministic_and_never_in_corridors() -> None:
    for name in TRAIN_SCENES:
        plan = load_scene(name)
        corridors = [s.rect for s in plan.rooms if s.kind == "corridor"]
        rng = np.random.default_rng(7)
        poses = [sample_training_spawn(plan, rng) for _ in range(100)]
        again = np.random.default_rng(7)
        assert poses == [sample_training_spawn(plan, again) for _ in range(100)]
        for x, y, yaw in poses:
            assert spawn_clearance_ok(plan, x, y)
            assert not any(r.contains(x, y) for r in corridors)
            assert -math.pi <= yaw < math.pi
        rooms_hit = {next(s.id for s in plan.rooms if s.rect.contains(x, y)) for x, y, _ in poses}
        assert len(rooms_hit) == sum(s.kind != "corridor" for s in plan.rooms)


def _reference_spawn(plan, rng: np.random.Generator) -> tuple[float, float, float]:
    """The sampler's rule written out plainly: a whole batch checked against every obstacle."""
    spaces = spawn_spaces(plan)
    r = spawn_area(plan, spaces[int(rng.integers(len(spaces)))])
    while True:
        xy = rng.uniform((r.x0, r.y0), (r.x1, r.y1), size=(32, 2))
        valid = np.flatnonzero(spawn_clearance_mask(plan, xy))
        if valid.size:
            x, y = xy[valid[0]]
            return (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


@given(seed=st.integers(0, 2**32 - 1), scene=st.sampled_from(["train_1", "test_B", "gen:3"]))
def test_sampler_equals_checking_every_obstacle(seed: int, scene: str) -> None:
    # The sampler skips obstacles out of a room's reach and tests candidates a few at a time;
    # neither may change a single spawn.
    plan = load_scene(scene)
    sampler = TrainingSpawnSampler(plan)
    fast, slow = np.random.default_rng(seed), np.random.default_rng(seed)
    assert [sampler.sample(fast) for _ in range(20)] == [
        _reference_spawn(plan, slow) for _ in range(20)
    ]


def test_spawn_errors(tiny) -> None:
    only_corridor = dataclasses.replace(
        tiny, rooms=(Space("hall", "corridor", Rect(0, 0, 5, 2)),), doors=(), furniture=()
    )
    with pytest.raises(ValueError, match="no room"):
        sample_training_spawn(only_corridor, np.random.default_rng(0))
    filled = dataclasses.replace(
        tiny,
        rooms=tiny.rooms[:1],
        doors=(),
        furniture=(Furniture("crate", "office", Rect(0.1, 0.1, 4.9, 3.9), 1.0),),
    )
    with pytest.raises(ValueError, match="room 'office' has no valid spawn area"):
        sample_training_spawn(filled, np.random.default_rng(0))


def test_evaluation_start(tiny) -> None:
    assert evaluation_start(tiny, 0) == (2.5, 2.5, 0.0)
    x, y, yaw = evaluation_start(tiny, 7)
    assert (x, y) == (7, 1.5) and yaw == pytest.approx(math.radians(270))
    with pytest.raises(ValueError, match="out of range"):
        evaluation_start(tiny, 8)
    with pytest.raises(ValueError, match="no evaluation starts"):
        evaluation_start(dataclasses.replace(tiny, evaluation_starts=None), 0)


def test_evaluation_start_indices_examples() -> None:
    assert evaluation_start_indices(60, 60) == list(range(60))
    assert evaluation_start_indices(60, 1) == [0]
    assert evaluation_start_indices(60, 2) == [0, 59]
    assert evaluation_start_indices(60, 4) == [0, 20, 39, 59]
    with pytest.raises(ValueError):
        evaluation_start_indices(60, 0)
    with pytest.raises(ValueError):
        evaluation_start_indices(60, 61)


@given(st.integers(1, 200).flatmap(lambda t: st.tuples(st.just(t), st.integers(1, t))))
def test_evaluation_start_indices_are_spread(total_and_n: tuple[int, int]) -> None:
    total, n = total_and_n
    picked = evaluation_start_indices(total, n)
    assert len(picked) == n and picked == sorted(set(picked))
    assert picked[0] == 0 and all(0 <= i < total for i in picked)
    if n > 1:
        assert picked[-1] == total - 1
        gaps = np.diff(picked)
        assert gaps.max() - gaps.min() <= 1
