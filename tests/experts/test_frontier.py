"""The frontier expert: target choice, bounds, no privileged reads, episodes, determinism."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts import FrontierExpert, frontier_config
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_CLOCK, DroneSpec

UNK, FREE, OCC = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
SPEC = GridSpec((0.0, 0.0), (60, 100), 0.1)  # 10 x 6 m
AZIMUTHS = np.arctan((DEFAULT_CAMERA.width / 2 - (np.arange(64) + 0.5)) / DEFAULT_CAMERA.fx)


def walled_room() -> np.ndarray:
    g = np.full(SPEC.shape, FREE, dtype=np.uint8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = OCC
    return g


def sensor_env(states: np.ndarray, pose: tuple[float, float, float], depth: float = 4.0):
    """Everything the expert may read, and nothing else: no floor plan, no explorable mask,
    no coverage (any other attribute access fails)."""
    x, y, yaw = pose
    ranges = np.full(64, depth, dtype=np.float32)
    scan = SimpleNamespace(
        depth=(ranges * np.cos(AZIMUTHS)).astype(np.float32), ranges=ranges, hit=ranges < 4.0
    )
    runtime = SimpleNamespace(
        grid=SimpleNamespace(states=states, spec=SPEC),
        world=SimpleNamespace(pose=(x, y, 1.2, yaw)),
        camera=SimpleNamespace(line_azimuths=AZIMUTHS),
    )
    return SimpleNamespace(
        runtime=runtime, last_line_scan=scan, drone=DroneSpec(), clock=DEFAULT_CLOCK
    )


class _Forbidden:
    """Stands for privileged data: touching it fails the test."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str):
        raise AssertionError(f"the expert read {self._name}.{attr}")


class SensorOnlyEnv:
    """A view of a real env exposing only the drone's own sensors and map to the expert."""

    def __init__(self, env: ExploreEnv) -> None:
        self._env = env

    @property
    def runtime(self):
        rt = self._env.runtime
        return SimpleNamespace(
            grid=SimpleNamespace(states=rt.grid.states, spec=rt.grid.spec),
            world=SimpleNamespace(pose=rt.world.pose),
            camera=SimpleNamespace(line_azimuths=rt.camera.line_azimuths),
            plan=_Forbidden("plan"),
            room_rects=_Forbidden("room_rects"),
        )

    @property
    def last_line_scan(self):
        return self._env.last_line_scan

    @property
    def drone(self) -> DroneSpec:
        return self._env.drone

    @property
    def clock(self):
        return self._env.clock


def fly(env: ExploreEnv, expert: FrontierExpert, seed: int, max_steps: int = 6000):
    """One episode; the expert only sees a :class:`SensorOnlyEnv`. Returns actions and info."""
    view = SensorOnlyEnv(env)
    obs, info = env.reset(seed=seed)
    expert.reset(view)
    actions = []
    for _ in range(max_steps):
        action = expert.act(view, obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return np.array(actions), info


def assert_in_bounds(actions: np.ndarray) -> None:
    assert actions.dtype == np.float32 and actions.shape[1] == 2
    assert (actions[:, 0] >= 0).all() and (actions[:, 0] <= 1).all()
    assert (np.abs(actions[:, 1]) <= 1).all()


def target_x(states: np.ndarray, pose: tuple[float, float, float]) -> float:
    expert = FrontierExpert()
    plan = expert.replan(sensor_env(states, pose))
    assert plan is not None
    return plan.target_xy[0]


def test_prefers_the_bigger_of_two_near_clusters() -> None:
    g = walled_room()
    g[25:35, 28:31] = UNK  # small unknown pocket 2 m west of the drone (x ~ 2.9 m)
    g[15:45, 69:72] = UNK  # big one 2 m east (x ~ 7.1 m)
    pose = (5.0, 3.0, math.pi / 2)  # facing north: both sides are as far to turn to
    assert target_x(g, pose) > 6.5
    mirrored = g[:, ::-1].copy()
    assert target_x(mirrored, pose) < 3.5


def test_prefers_the_nearer_of_two_equal_clusters() -> None:
    g = walled_room()
    g[15:45, 38:41] = UNK  # 1 m west of the drone
    g[15:45, 88:91] = UNK  # 4 m east
    pose = (5.0, 3.0, math.pi / 2)
    assert target_x(g, pose) < 5.0


def test_path_stays_clear_of_walls() -> None:
    g = walled_room()
    g[:, 50] = OCC
    g[5:15, 50] = FREE  # a 1 m gap near the south wall
    g[20:40, 85:88] = UNK  # the frontier beyond the partition
    expert = FrontierExpert()
    plan = expert.replan(sensor_env(g, (2.0, 4.0, 0.0)))
    assert plan is not None and plan.target_xy[0] > 8.0
    iy, ix = SPEC.world_to_cell(plan.tracker.points[1:, 0], plan.tracker.points[1:, 1])
    blocked = np.argwhere(g != FREE)
    d = np.hypot(iy[:, None] - blocked[None, :, 0], ix[:, None] - blocked[None, :, 1]) * 0.1
    assert d.min() >= frontier_config().profile.min_clearance - 1e-6


def test_no_frontier_spins_then_hovers() -> None:
    g = walled_room()
    g[10:50, 70:] = OCC  # a walled-off unknown area: no frontier on this side
    g[11:49, 71:99] = UNK
    env = sensor_env(g, (3.0, 3.0, 0.0))
    expert = FrontierExpert()
    expert.reset(env)
    actions = np.array([expert.act(env, {}) for _ in range(80)])
    assert_in_bounds(actions)
    assert expert.finished and expert.plan is None
    np.testing.assert_array_equal(actions[-10:], 0.0)
    assert (np.abs(actions[:20, 1]) == 1.0).all()  # the initial spin


@settings(max_examples=30, deadline=None)
@given(
    boxes=st.lists(
        st.tuples(st.integers(1, 55), st.integers(1, 95), st.integers(1, 8), st.integers(1, 8)),
        max_size=6,
    ),
    unknown=st.tuples(st.integers(1, 50), st.integers(1, 90), st.integers(3, 10)),
    x=st.floats(0.5, 9.5),
    y=st.floats(0.5, 5.5),
    yaw=st.floats(-math.pi, math.pi),
    depth=st.floats(0.2, 4.0),
    mode=st.sampled_from(["standard", "challenging"]),
)
def test_actions_always_within_bounds(boxes, unknown, x, y, yaw, depth, mode) -> None:
    g = walled_room()
    for r, c, h, w in boxes:
        g[r : r + h, c : c + w] = OCC
    r, c, n = unknown
    g[r : r + n, c : c + n] = UNK
    config = replace(frontier_config(mode), initial_spin=False)
    expert = FrontierExpert(mode=mode, seed=1, config=config)
    env = sensor_env(g, (x, y, yaw), depth)
    expert.reset(env)
    actions = np.array([expert.act(env, {}) for _ in range(12)])
    assert_in_bounds(actions)


def test_tiny_episode_covers_80_percent_without_collision_or_plan() -> None:
    env = ExploreEnv(scene="tiny")
    actions, info = fly(env, FrontierExpert(seed=0), seed=0)
    assert info["coverage"] >= 0.8 and not info["collided"]
    assert_in_bounds(actions)


def test_challenging_mode_on_tiny() -> None:
    expert = FrontierExpert(mode="challenging", seed=3)
    assert expert.kind == "frontier_challenging" and FrontierExpert().kind == "frontier"
    actions, info = fly(ExploreEnv(scene="tiny"), expert, seed=3)
    assert info["coverage"] >= 0.8 and not info["collided"]
    assert_in_bounds(actions)


def test_same_seeds_same_actions() -> None:
    runs = [fly(ExploreEnv(scene="tiny"), FrontierExpert(seed=7), seed=11)[0] for _ in range(2)]
    np.testing.assert_array_equal(runs[0], runs[1])
    again = fly(ExploreEnv(scene="tiny"), FrontierExpert(seed=7), seed=11)[0]
    np.testing.assert_array_equal(runs[0], again)


def test_unknown_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="mode"):
        FrontierExpert(mode="reckless")


@pytest.mark.slow
def test_test_a_evaluation_starts_mostly_succeed() -> None:
    results = []
    for spawn in (0, 29, 59):
        env = ExploreEnv(scene="test_A", spawn=spawn)
        _, info = fly(env, FrontierExpert(seed=spawn), seed=spawn)
        results.append(info["coverage"] >= 0.8 and not info["collided"])
    assert sum(results) >= 2
