"""Planning and following helpers of the frontier expert, on hand-made grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.experts.following import (
    FollowerConfig,
    FootprintGuard,
    PathTracker,
    depth_line_speed_cap,
    pursue,
)
from uav_lerobot.experts.planning import (
    CostProfile,
    Wavefront,
    clearance_map,
    descend,
    step_costs,
    unknown_directions,
    viewpoints,
    wavefront,
)
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.frontiers import planning_states
from uav_lerobot.mapping.grid import GridSpec

UNK, FREE, OCC = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
RES = 0.1


def room_with_wall(gap: bool = True) -> np.ndarray:
    """A 40 x 60 free room walled all round, split by a wall at column 30 with a 1 m gap."""
    g = np.full((40, 60), FREE, dtype=np.uint8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = OCC
    g[:, 30] = OCC
    if gap:
        g[15:25, 30] = FREE
    return g


def costs_for(g: np.ndarray, profile: CostProfile | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Step costs and clearance of grid ``g``, as the expert computes them."""
    clearance = clearance_map(g != FREE, RES)
    return step_costs(clearance, profile or CostProfile(), RES), clearance


def test_planning_states_fills_pin_holes_not_wall_insides() -> None:
    g = np.full((20, 20), FREE, dtype=np.uint8)
    g[5, 5] = UNK  # a hole between rays
    g[10:13, :] = OCC
    g[11, :] = UNK  # the inside of a wall: behind its occupied faces
    out = planning_states(g)
    assert out[5, 5] == FREE
    assert (out[11, :] == UNK).all()
    assert out is not g and g[5, 5] == UNK


def test_clearance_is_euclidean_distance_to_blocked_cells() -> None:
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[10, 10] = True
    c = clearance_map(blocked, RES)
    assert c[10, 10] == 0.0
    assert c[10, 15] == pytest.approx(0.5, abs=1e-5)
    assert c[13, 14] == pytest.approx(0.5, abs=1e-5)
    assert np.isinf(clearance_map(np.zeros((3, 3), bool), RES)).all()


def test_inflation_removes_cells_near_walls_and_unknown() -> None:
    g = room_with_wall()
    g[30:40, 40:60] = UNK
    cost, clearance = costs_for(g)
    profile = CostProfile()
    assert np.isinf(cost[clearance < profile.min_clearance]).all()
    assert np.isinf(cost[g != FREE]).all()
    assert np.isfinite(cost[20, 15])
    # Nearer obstacles cost more; the challenging profile's wall hugging reverses that far out.
    assert cost[20, 15] < cost[20, 26]
    hug = CostProfile(
        min_clearance=0.33,
        comfort_clearance=0.45,
        near_weight=1.0,
        hug_clearance=0.5,
        hug_span=0.6,
        far_weight=1.5,
    )
    hug_cost, _ = costs_for(g, hug)
    assert hug_cost[20, 15] > hug_cost[6, 15]


def test_path_through_gap_avoids_obstacles() -> None:
    g = room_with_wall()
    cost, clearance = costs_for(g)
    start, goal = (8, 10), (32, 50)
    field = wavefront(cost, start)
    assert np.isfinite(field[goal])
    path = descend(field, cost, goal, np.isfinite(cost))
    assert path[0] == goal and path[-1] == start
    cells = np.array(path)
    assert (clearance[cells[:, 0], cells[:, 1]] >= CostProfile().min_clearance).all()
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1  # 8-connected moves
    assert any(r in range(15, 25) for r, c in path if c == 30)  # through the gap


def test_unreachable_target_is_infinite_and_has_no_path() -> None:
    g = room_with_wall(gap=False)
    cost, _ = costs_for(g)
    field = wavefront(cost, (20, 10))
    assert np.isinf(field[20, 50])
    assert descend(field, cost, (20, 50), np.isfinite(cost)) == [(20, 50)]


def test_wavefront_rounds_are_exact_within_their_radius() -> None:
    g = room_with_wall()
    cost, _ = costs_for(g)
    full = wavefront(cost, (8, 10))
    wave = Wavefront(cost, (8, 10))
    wave.run(until=12)
    assert not wave.converged
    partial = wave.field
    exact = partial <= wave.exact_radius
    assert exact.any()
    np.testing.assert_allclose(partial[exact], full[exact], rtol=1e-6)
    assert (partial >= full - 1e-4).all()  # elsewhere an upper bound (a real path)
    wave.run()
    assert wave.converged and math.isinf(wave.exact_radius)
    np.testing.assert_array_equal(wave.field, full)


def test_viewpoints_see_frontier_from_its_free_side() -> None:
    g = np.full((30, 30), FREE, dtype=np.uint8)
    g[:, :2] = OCC
    g[20:, :] = UNK  # unknown to the north (higher rows)
    cells = np.array([[19, 15]])
    directions = unknown_directions(g, cells)
    np.testing.assert_allclose(directions, [[1.0, 0.0]])
    free = g == FREE
    cost, _ = costs_for(g)
    field = wavefront(cost, (5, 15))
    price, view = viewpoints(field, free, free, cells, directions, 15, (0.0, 0.35, -0.35), 0.1)
    assert np.isfinite(price[0])
    assert view[0, 0] < 19  # south of the frontier, the side it is seen from
    blocked = free.copy()
    blocked[18, :] = False  # a wall right behind the frontier cell: no line of sight
    price, _ = viewpoints(field, blocked, free, cells, directions, 15, (0.0,), 0.1)
    assert np.isinf(price[0])
    far = free.copy()
    far[12:, :] = False  # may only stand 8+ cells away: still seen, from farther back
    price, view = viewpoints(field, free, far, cells, directions, 15, (0.0,), 0.1)
    assert np.isfinite(price[0]) and view[0, 0] < 12


def guard_near_wall() -> tuple[FootprintGuard, np.ndarray]:
    spec = GridSpec((0.0, 0.0), (40, 40), RES)
    g = np.full((40, 40), FREE, dtype=np.uint8)
    g[:, 25] = OCC  # a wall face at x = 2.55 m
    guard = FootprintGuard(spec, (0.275, 0.275), 0.01, 0.25, 1.0, 1.0)
    return guard, g


def test_guard_stops_before_a_wall_and_allows_moving_away() -> None:
    guard, g = guard_near_wall()
    pose = (2.0, 2.0, 0.0)  # facing the wall, 0.275 m of gap (less the cell's half)
    assert guard.filter(g, pose, (1.0, 0.0)) != (1.0, 0.0)
    away = (2.0, 2.0, math.pi)
    assert guard.filter(g, away, (1.0, 0.0)) == (1.0, 0.0)
    far = (1.0, 2.0, 0.0)
    assert guard.filter(g, far, (1.0, 0.0)) == (1.0, 0.0)


def test_guard_refuses_turning_in_place_within_the_bounding_circle() -> None:
    guard, g = guard_near_wall()
    g[:, 25] = FREE
    g[17, :] = OCC  # a wall to the south, its cells centred on y = 1.75 m
    tight = (2.0, 2.1, 0.0)  # 0.35 m: the corners would sweep into it
    assert guard.filter(g, tight, (0.0, 1.0)) == (0.0, 0.0)
    roomy = (2.0, 2.3, 0.0)  # 0.55 m: more than the 0.39 m circumradius plus the cell
    assert guard.filter(g, roomy, (0.0, 1.0)) == (0.0, 1.0)
    escape = guard.escape(g, tight)
    assert escape is not None and escape[0] > 0.0  # moves on rather than turning


def cluttered_guard(seed: int) -> tuple[FootprintGuard, np.ndarray, tuple[float, float, float]]:
    """A guard on a 40 x 40 grid of random walls and unseen cells, and a pose clear of them."""
    rng = np.random.default_rng(seed)
    density = rng.uniform(0.01, 0.2)  # of walls, and as many unseen cells
    g = rng.choice(
        np.array([FREE, OCC, UNK], np.uint8), p=[1 - 2 * density, density, density], size=(40, 40)
    )
    guard = FootprintGuard(
        GridSpec((0.0, 0.0), (40, 40), RES), (0.275, 0.275), 0.05, 0.25, 1.0, 1.0
    )
    x, y, yaw = rng.uniform(1.5, 2.5), rng.uniform(1.5, 2.5), rng.uniform(-math.pi, math.pi)
    g[int(y / RES) - 3 : int(y / RES) + 4, int(x / RES) - 3 : int(x / RES) + 4] = FREE
    return guard, g, (x, y, yaw)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), forward=st.floats(0, 1), turn=st.floats(-1, 1))
def test_guard_filter_takes_the_first_fallback_whose_step_keeps_the_gap(
    seed: int, forward: float, turn: float
) -> None:
    guard, g, pose = cluttered_guard(seed)
    points = guard.nearby_obstacles(g, pose[0], pose[1])
    needed = min(guard.margin, guard.clearance(points, *pose)) - 1e-6
    fallbacks = [(forward, turn), (0.5 * forward, turn), (0.25 * forward, turn), (0.0, turn)]
    fallbacks += [(0.5 * forward, 0.0), (0.25 * forward, 0.0)]
    safe = [a for a in fallbacks if guard.step_clearance(points, pose, a) >= needed]
    assert guard.filter(g, pose, (forward, turn)) == (safe[0] if safe else (0.0, 0.0))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), horizon=st.integers(1, 6))
def test_guard_escape_with_shorter_is_the_first_horizon_halving_that_has_a_move(
    seed: int, horizon: int
) -> None:
    guard, g, pose = cluttered_guard(seed)
    expected, h = None, horizon
    while expected is None and h >= 1:
        expected = guard.escape(g, pose, h)
        h //= 2
    assert guard.escape(g, pose, horizon, shorter=True) == expected


def test_guard_treats_unknown_as_obstacle_unless_known_free() -> None:
    guard, g = guard_near_wall()
    g[:, 25] = UNK  # unseen: may be a wall corner
    pose = (2.0, 2.0, 0.0)
    assert guard.filter(g, pose, (1.0, 0.0)) != (1.0, 0.0)
    guard.mark_free(2.5, 2.0, 0.6)  # the drone has been there
    assert guard.known_free[20, 25]
    assert guard.filter(g, pose, (1.0, 0.0)) == (1.0, 0.0)


def test_depth_line_caps_speed_in_the_lane_only() -> None:
    az = np.linspace(0.9, -0.9, 64)
    far = np.full(64, 4.0)
    assert depth_line_speed_cap(far, far, az, 0.275, 0.275, 0.03, 0.1, 0.8, 1.0) == 1.0
    ranges = far.copy()
    ranges[30:34] = 0.6  # something 0.6 m ahead in the centre
    depth = ranges * np.cos(az)
    cap = depth_line_speed_cap(depth, ranges, az, 0.275, 0.275, 0.03, 0.1, 0.8, 1.0)
    assert 0.0 < cap < 0.5
    ranges[30:34] = 0.3
    depth = ranges * np.cos(az)
    assert depth_line_speed_cap(depth, ranges, az, 0.275, 0.275, 0.03, 0.1, 0.8, 1.0) == 0.0


def test_pursuit_turns_in_place_for_large_errors() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    ahead = PathTracker(points.copy())
    forward, turn = pursue(ahead, (0.0, 0.0, 0.0), math.inf, FollowerConfig(), 1.0)
    assert forward == pytest.approx(1.0) and turn == pytest.approx(0.0)
    behind = PathTracker(points.copy())
    forward, turn = pursue(behind, (0.0, 0.0, math.pi / 2), math.inf, FollowerConfig(), 1.0)
    assert forward == 0.0 and turn == -1.0
