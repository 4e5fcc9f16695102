"""The smooth-turn expert: its control law, its committed side, bounds and episodes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.smooth import (
    SmoothConfig,
    SmoothExpert,
    committed_error,
    smooth_command,
)
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_CLOCK, DroneSpec

UNK, FREE, OCC = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
CONFIG = SmoothConfig()
errors = st.floats(-math.pi, math.pi)
clearances = st.floats(0.0, 1.0)


@settings(max_examples=200, deadline=None)
@given(error=st.floats(-3 * math.pi, 3 * math.pi), clearance=clearances)
def test_commands_lie_in_the_action_box(error: float, clearance: float) -> None:
    forward, yaw = smooth_command(error, clearance, CONFIG)
    assert 0.0 <= forward <= 1.0 and -1.0 <= yaw <= 1.0


@settings(max_examples=200, deadline=None)
@given(a=errors, b=errors, clearance=clearances)
def test_yaw_is_a_continuous_function_of_the_heading_error(
    a: float, b: float, clearance: float
) -> None:
    """Lipschitz with the gain: small errors give small yaw rates, no bang-bang switch."""
    yaw_a = smooth_command(a, clearance, CONFIG)[1]
    yaw_b = smooth_command(b, clearance, CONFIG)[1]
    assert abs(yaw_a - yaw_b) <= CONFIG.yaw_gain * abs(a - b) + 1e-9
    assert abs(yaw_a) <= CONFIG.yaw_gain * abs(a) + 1e-9
    assert yaw_a * a >= 0.0  # turns towards the target


@settings(max_examples=200, deadline=None)
@given(a=errors, b=errors, clearance=clearances)
def test_forward_falls_smoothly_with_the_heading_error_and_the_clearance(
    a: float, b: float, clearance: float
) -> None:
    forward_a = smooth_command(a, clearance, CONFIG)[0]
    forward_b = smooth_command(b, clearance, CONFIG)[0]
    if abs(a) <= abs(b):
        assert forward_a >= forward_b - 1e-12
    assert abs(forward_a - forward_b) <= CONFIG.max_forward * abs(a - b) + 1e-9  # |d cos^2| <= 1
    if abs(a) >= math.pi / 2:
        assert forward_a == 0.0
    assert smooth_command(0.0, clearance, CONFIG)[0] == pytest.approx(
        CONFIG.max_forward * clearance
    )


@settings(max_examples=100, deadline=None)
@given(
    first=st.floats(CONFIG.commit_angle, math.pi),
    wiggle=st.lists(st.floats(CONFIG.commit_angle, math.pi), min_size=1, max_size=20),
    start_left=st.booleans(),
)
def test_a_target_behind_never_makes_it_alternate(
    first: float, wiggle: list[float], start_left: bool
) -> None:
    """The error of a target straight behind flips sign from step to step (-pi vs pi); the
    side chosen first is kept, the error taken the long way round."""
    sign = 1.0 if start_left else -1.0
    error, side = committed_error(sign * first, 0.0, CONFIG.commit_angle)
    assert side == sign and error == sign * first
    for i, magnitude in enumerate(wiggle):
        flipped = magnitude * (-sign if i % 2 == 0 else sign)
        error, side = committed_error(flipped, side, CONFIG.commit_angle)
        assert side == sign and error * sign > 0.0
        assert smooth_command(error, 1.0, CONFIG)[1] * sign > 0.0


def test_the_side_is_chosen_again_once_the_target_is_in_front() -> None:
    _, side = committed_error(-3.0, 1.0, CONFIG.commit_angle)
    assert side == 1.0
    error, side = committed_error(-0.5, side, CONFIG.commit_angle)
    assert (error, side) == (-0.5, -1.0)


def test_bad_configs_are_refused() -> None:
    with pytest.raises(ValueError, match="yaw_gain"):
        SmoothConfig(yaw_gain=0.0)
    with pytest.raises(ValueError, match="commit_angle"):
        SmoothConfig(commit_angle=4.0)


SPEC = GridSpec((0.0, 0.0), (60, 100), 0.1)  # 10 x 6 m
AZIMUTHS = np.arctan((DEFAULT_CAMERA.width / 2 - (np.arange(64) + 0.5)) / DEFAULT_CAMERA.fx)


def sensor_env(states: np.ndarray, pose: tuple[float, float, float], depth: float):
    """Only what the expert may read: its grid, pose, depth line and limits."""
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


@settings(max_examples=25, deadline=None)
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
)
def test_actions_always_within_bounds(boxes, unknown, x, y, yaw, depth) -> None:
    g = np.full(SPEC.shape, FREE, dtype=np.uint8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = OCC
    for r, c, h, w in boxes:
        g[r : r + h, c : c + w] = OCC
    r, c, n = unknown
    g[r : r + n, c : c + n] = UNK
    expert = SmoothExpert(seed=1)
    env = sensor_env(g, (x, y, yaw), depth)
    expert.reset(env)
    actions = np.array([expert.act(env, {}) for _ in range(12)])
    assert actions.dtype == np.float32 and actions.shape == (12, 2)
    assert (actions[:, 0] >= 0).all() and (actions[:, 0] <= 1).all()
    assert (np.abs(actions[:, 1]) <= 1).all()


def _episode(scene: str, spawn: int | str, seed: int) -> tuple[np.ndarray, dict]:
    env = ExploreEnv(scene=scene, observations="O4", spawn=spawn)
    obs, info = env.reset(seed=seed)
    expert = SmoothExpert(seed=seed)
    expert.reset(env)
    actions = []
    while True:
        actions.append(expert.act(env, obs))
        obs, _, terminated, truncated, info = env.step(actions[-1])
        if terminated or truncated:
            break
    return np.array(actions), info


@pytest.mark.parametrize(("spawn", "seed"), [("train", 0), (3, 3)])
def test_a_tiny_episode_flies_forward_and_covers_the_floor_without_collision(
    spawn: int | str, seed: int
) -> None:
    actions, info = _episode("tiny", spawn, seed)
    assert info["coverage"] >= 0.8 and not info["collided"], info
    assert actions[:, 0].mean() > 0.2
    assert (np.abs(actions[:, 1]) < 0.999).mean() > 0.3  # most steps are not full turns


def test_a_generated_floor_is_explored_while_moving() -> None:
    """gen:301 (a validation floor) start 0: 80 % without collision, few stops, never a full
    turn followed by the opposite one."""
    actions, info = _episode("gen:301", 0, 0)
    assert info["is_success"] and not info["collided"], info
    assert (actions[:, 0] < 0.05).mean() < 0.35
    yaw = actions[:, 1]
    assert not ((np.abs(yaw[:-1]) > 0.99) & (yaw[:-1] * yaw[1:] < -0.98)).any()


def test_same_seeds_same_actions() -> None:
    first, _ = _episode("tiny", "train", 7)
    again, _ = _episode("tiny", "train", 7)
    np.testing.assert_array_equal(first, again)
    assert SmoothExpert().kind == "smooth"
