"""The memoryless window-frontier pilot: ray tests, locality, no memory, episodes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.frontier import sensors
from uav_lerobot.experts.window import (
    WallFollower,
    WindowFrontierPilot,
    WindowPilotConfig,
    frontier_cells,
    segment_clear,
    sure_gain,
)
from uav_lerobot.mapping.cells import CellState, MapClass

UNK, FREE, OCC = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)


def _free(shape: tuple[int, int] = (40, 40)) -> np.ndarray:
    return np.full(shape, FREE, dtype=np.uint8)


def test_a_ray_gains_the_first_unknown_cell_unless_a_wall_comes_first() -> None:
    states = _free()
    states[18:23, 30:33] = UNK  # east of the origin
    states[5:8, 18:23] = UNK  # south of it (rows grow with y)
    states[10, 15:25] = OCC  # ... behind a wall
    blocked = np.zeros_like(states, dtype=bool)
    angles = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])  # east, north, west, south
    gain = sure_gain(states, blocked, (20.5, 20.5), angles, max_cells=15)
    assert gain.tolist() == [True, False, False, False]
    # beyond the range: nothing; a blocked (outside the disk) cell stops the ray too
    assert not sure_gain(states, blocked, (20.5, 20.5), angles[:1], max_cells=8)[0]
    blocked[:, 28:] = True
    assert not sure_gain(states, blocked, (20.5, 20.5), angles[:1], max_cells=15)[0]


def test_a_segment_is_clear_unless_an_occupied_cell_lies_before_its_end() -> None:
    states = _free()
    states[10, 20] = OCC
    ends = np.array([[10, 25], [10, 15], [15, 20], [10, 20]])
    assert segment_clear(states, (10, 10), ends).tolist() == [False, True, True, True]


@settings(max_examples=30, deadline=None)
@given(y0=st.integers(0, 39), x0=st.integers(0, 39), y1=st.integers(0, 39), x1=st.integers(0, 39))
def test_segments_over_free_space_are_clear_both_ways(y0: int, x0: int, y1: int, x1: int) -> None:
    states = _free()
    forward = segment_clear(states, (y0, x0), np.array([[y1, x1]]))[0]
    backward = segment_clear(states, (y1, x1), np.array([[y0, x0]]))[0]
    assert forward and backward


def test_frontiers_skip_unknown_cells_beside_walls_and_small_clusters() -> None:
    states = _free()
    states[:, 30:] = UNK  # a long unknown edge: a frontier along column 29
    states[5, 10] = UNK  # a single unknown pin-prick: 4 frontier cells in a cross ...
    states[30:35, 5] = OCC  # a wall with unknown cells behind it: no frontier
    states[30:35, 4] = UNK
    cells = frontier_cells(states, np.zeros_like(states, dtype=bool), min_cluster=5)
    assert set(cells[:, 1].tolist()) == {29}
    assert len(cells) == 40
    # unknown cells marked unseeable (beyond the disk) make no frontier
    unseeable = np.zeros_like(states, dtype=bool)
    unseeable[:, 30:] = True
    assert frontier_cells(states, unseeable, min_cluster=5).size == 0


def _flown(scene: str, spawn: int | str, steps: int, seed: int = 0) -> ExploreEnv:
    env = ExploreEnv(scene=scene, observations="O4", spawn=spawn)
    obs, _ = env.reset(seed=seed)
    pilot = WindowFrontierPilot()
    for _ in range(steps):
        obs, *_ = env.step(pilot.act(env, obs))
    env.last_obs = obs  # type: ignore[attr-defined]
    return env


def test_it_flies_into_seen_space_then_turns_in_place_to_look_behind() -> None:
    """At the spawn only the camera's fan is FREE, so there is no room to turn (UNKNOWN counts
    as an obstacle): it moves forward first, then turns in place to look at the rest."""
    env = ExploreEnv(scene="test_A", observations="O4", spawn=0)
    obs, _ = env.reset(seed=0)
    pilot = WindowFrontierPilot()
    actions = []
    for _ in range(12):
        actions.append(pilot.act(env, obs))
        obs, *_ = env.step(actions[-1])
    assert actions[0][0] > 0.0
    assert any(a[0] == 0.0 and a[1] != 0.0 for a in actions[1:])


@pytest.mark.parametrize("steps", [40, 120])
def test_actions_depend_only_on_the_map_inside_the_disk(steps: int) -> None:
    """No memory (a fresh pilot and a used one agree, twice over) and no reads beyond the disk:
    scrambling the grid outside the 4.5 m disk leaves the action unchanged."""
    env = _flown("test_B", 0, steps)
    used = WindowFrontierPilot()
    first = used.act(env, env.last_obs)
    assert np.array_equal(first, used.act(env, env.last_obs))
    assert np.array_equal(first, WindowFrontierPilot().act(env, env.last_obs))

    s = sensors(env)
    x, y, _ = s.pose
    rows, cols = np.mgrid[0 : s.states.shape[0], 0 : s.states.shape[1]]
    cx, cy = s.spec.cell_to_world(rows, cols)
    beyond = np.hypot(cx - x, cy - y) > 4.5 + 2 * s.spec.resolution
    scrambled = s.states.copy()
    rng = np.random.default_rng(0)
    scrambled[beyond] = rng.choice([UNK, FREE, OCC], size=int(beyond.sum())).astype(np.uint8)
    pilot = WindowFrontierPilot()
    assert np.array_equal(pilot.decide(s), pilot.decide(replace(s, states=scrambled)))
    # the footprint guard after it reads the grid too
    action = pilot.decide(s)
    action = pilot.wall.act(env.last_obs) if action is None else action
    assert np.array_equal(first, pilot.guarded(s, action))
    assert np.array_equal(first, pilot.guarded(replace(s, states=scrambled), action))


def test_the_wall_follower_keeps_the_wall_on_its_left_and_turns_at_walls_ahead() -> None:
    occupancy = np.full((64, 64), int(MapClass.FREE), dtype=np.uint8)
    occupancy[25:40, 27] = MapClass.OCCUPIED  # 0.675 m to the left, beside the drone
    open_ahead = {"occupancy": occupancy, "depth_line": np.full(64, 4.0, dtype=np.float32)}
    forward, yaw = WallFollower().act(open_ahead)
    assert forward == 1.0 and 0.0 < yaw < 0.2  # a little too far: bend towards it
    wall_ahead = {**open_ahead, "depth_line": np.full(64, 0.8, dtype=np.float32)}
    assert WallFollower().act(wall_ahead).tolist() == [0.0, -1.0]


@pytest.mark.parametrize(("scene", "spawn"), [("tiny", "train"), ("test_A", 0), ("test_C", 31)])
def test_episodes_reach_the_coverage_goal_without_collision(scene: str, spawn) -> None:
    env = ExploreEnv(scene=scene, observations="O4", spawn=spawn)
    obs, info = env.reset(seed=0)
    pilot = WindowFrontierPilot()
    while True:
        obs, _, terminated, truncated, info = env.step(pilot.act(env, obs))
        if terminated or truncated:
            break
    assert info["is_success"] and not info["collided"], info
    assert info["coverage"] >= 0.8


class _Unguarded(WindowFrontierPilot):
    def guarded(self, s, action):  # type: ignore[no-untyped-def]
        return action


def _fly_until(pilot: WindowFrontierPilot, scene: str, spawn: int, seconds: float) -> dict:
    env = ExploreEnv(scene=scene, observations="O4", spawn=spawn)
    obs, info = env.reset(seed=0)
    while info.get("time_s", 0.0) < seconds:
        obs, _, terminated, truncated, info = env.step(pilot.act(env, obs))
        if terminated or truncated:
            break
    return info


def test_the_footprint_guard_keeps_it_off_the_door_frame_it_hit_without() -> None:
    """test_B start 43: unguarded, the pilot clips a 0.9 m doorway's frame after 32 s (as in
    the unguarded pilot's test-floor evaluation); guarded, it flies on without contact."""
    unguarded = _fly_until(_Unguarded(), "test_B", 43, 60.0)
    assert unguarded["collided"] and unguarded["time_s"] < 40.0
    guarded = _fly_until(WindowFrontierPilot(), "test_B", 43, 60.0)
    assert not guarded["collided"] and guarded["time_s"] >= 60.0


def test_the_guard_slows_a_move_towards_a_wall_and_passes_it_in_the_open() -> None:
    env = _flown("test_A", 0, 0)
    pilot = WindowFrontierPilot()
    s = sensors(env)
    x, y, yaw = s.pose
    ahead = np.array([x + 1.0 * math.cos(yaw), y + 1.0 * math.sin(yaw)])
    iy, ix = (int(v) for v in s.spec.world_to_cell(*ahead))
    walled = s.states.copy()
    walled[iy - 5 : iy + 6, ix - 5 : ix + 6] = OCC  # a block from 0.45 m ahead, 1.1 m wide
    blocked = replace(s, states=walled)
    forward, turn = pilot.guarded(blocked, np.array([1.0, 0.0], np.float32))
    assert forward < 1.0
    assert pilot.guarded(s, np.array([1.0, 0.0], np.float32)).tolist() == [1.0, 0.0]


def test_without_the_look_step_it_flies_where_it_would_have_turned() -> None:
    env = _flown("test_A", 0, 5)  # now it has room, and turns in place to look behind
    look = WindowFrontierPilot().act(env, env.last_obs)
    no_look = WindowFrontierPilot(WindowPilotConfig(min_gain=10_000)).act(env, env.last_obs)
    assert look[0] == 0.0 and look[1] != 0.0
    assert not np.array_equal(no_look, look)
