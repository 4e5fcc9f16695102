"""The frontier guide: the nearest frontier by path on the drone's own grid, as three numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.frontier_guide import NO_FRONTIER, FrontierGuide
from uav_lerobot.mapping.grid import GridSpec

UNKNOWN, FREE, OCCUPIED = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
RES = 0.1


def _walled(ny: int, nx: int, fill: int = FREE) -> np.ndarray:
    states = np.full((ny, nx), fill, dtype=np.uint8)
    states[[0, -1], :] = OCCUPIED
    states[:, [0, -1]] = OCCUPIED
    return states


def _corridor() -> tuple[GridSpec, np.ndarray]:
    """A 4 m x 10 m walled corridor, mapped up to x = 6 m and unknown beyond."""
    states = _walled(40, 100)
    states[1:-1, 60:-1] = UNKNOWN
    return GridSpec((0.0, 0.0), states.shape, RES), states


def _two_rooms() -> tuple[GridSpec, np.ndarray]:
    """6 m x 6 m split by a wall at x = 3 m with a gap at the top. Unknown space lies behind the
    wall close to the drone (by straight line) and in the left room's far corner (by path)."""
    states = _walled(60, 60)
    states[:51, 30] = OCCUPIED
    states[1:21, 31:-1] = UNKNOWN
    states[40:-1, 1:6] = UNKNOWN
    return GridSpec((0.0, 0.0), states.shape, RES), states


def _blocked_cells(states: np.ndarray, path: np.ndarray, spec: GridSpec) -> int:
    iy, ix = spec.world_to_cell(path[:, 0], path[:, 1])
    return int(np.count_nonzero(states[iy, ix] == OCCUPIED))


@pytest.mark.parametrize(
    ("yaw", "cos", "sin"), [(0.0, 1.0, 0.0), (math.pi / 2, 0.0, -1.0), (math.pi, -1.0, 0.0)]
)
def test_the_guide_points_down_the_corridor_in_the_drone_frame(yaw, cos, sin) -> None:
    spec, states = _corridor()
    guide = FrontierGuide(spec)(states, 1.05, 2.05, yaw)
    assert guide.dtype == np.float32 and guide.shape == (3,)
    assert guide[0] == pytest.approx(cos, abs=0.05) and guide[1] == pytest.approx(sin, abs=0.05)
    # The frontier is the last mapped column, x = 5.95 m: 4.9 m of path, read against 15 m.
    assert guide[2] == pytest.approx(4.9 / 15.0, abs=0.01)


def test_the_nearest_frontier_is_nearest_by_path_around_walls() -> None:
    spec, states = _two_rooms()
    guide = FrontierGuide(spec)
    path, leg = guide.path(states, 2.55, 1.05)
    assert _blocked_cells(states, path, spec) == 0
    end_x, end_y = path[-1]
    assert end_x < 1.0 and end_y > 3.5  # the left room's corner, not behind the wall at 1.3 m
    # The corner is in plain sight across the left room: one straight leg to it.
    assert leg == len(path) - 1
    out = guide(states, 2.55, 1.05, 0.0)
    bearing = math.atan2(end_y - 1.05, end_x - 2.55)
    np.testing.assert_allclose(out[:2], [math.cos(bearing), math.sin(bearing)], atol=1e-6)
    assert out[2] == pytest.approx(math.hypot(end_x - 2.55, end_y - 1.05) / 15.0, rel=1e-5)


def test_the_guide_points_at_the_doorway_when_the_frontier_lies_beyond_it() -> None:
    spec, states = _two_rooms()
    states[40:-1, 1:6] = FREE  # the left room fully mapped: only the right room is left
    guide = FrontierGuide(spec)
    path, leg = guide.path(states, 2.55, 1.05)
    assert _blocked_cells(states, path, spec) == 0
    assert 0 < leg < len(path) - 1 and path[leg][1] > 4.5  # the leg ends at the gap (y > 5.1 m)
    out = guide(states, 2.55, 1.05, math.pi / 2)  # facing the gap, up the wall
    assert out[0] > 0.95 and abs(out[1]) < 0.3
    assert out[2] > (5.1 - 1.05 + 5.1 - 2.0) / 15.0  # up to the gap, then down to y = 2 m


def test_no_reachable_frontier_reads_no_bearing_and_far() -> None:
    spec = GridSpec((0.0, 0.0), (30, 30), RES)
    known = _walled(30, 30)
    np.testing.assert_array_equal(FrontierGuide(spec)(known, 1.5, 1.5, 0.0), NO_FRONTIER)
    sealed = known.copy()
    sealed[20:28, 20:28] = OCCUPIED  # a closed box with unknown space inside: no free side
    sealed[22:26, 22:26] = UNKNOWN
    np.testing.assert_array_equal(FrontierGuide(spec)(sealed, 0.5, 0.5, 1.0), NO_FRONTIER)


def test_frontiers_nearer_than_min_range_are_passed_over() -> None:
    spec, states = _corridor()
    states[18:23, 4:9] = UNKNOWN  # a pocket just behind the drone at x = 1.05 m
    near, _ = FrontierGuide(spec, min_range=0.0).path(states, 1.05, 2.05)
    far, _ = FrontierGuide(spec, min_range=0.5).path(states, 1.05, 2.05)
    start = np.array([1.05, 2.05])
    assert np.hypot(*(near[-1] - start)) < 0.5
    assert np.hypot(*(far[-1] - start)) >= 0.5 - RES


def test_the_search_keeps_its_clearance_unless_the_drone_is_near_a_wall() -> None:
    spec, states = _corridor()
    states[1:-1, 30] = OCCUPIED
    states[20, 30] = FREE  # a one-cell slit in a wall across the corridor
    guide = FrontierGuide(spec, clearance=0.2)
    np.testing.assert_array_equal(guide(states, 1.05, 2.05, 0.0), NO_FRONTIER)
    hugging, _ = guide.path(states, 1.05, 0.15)  # 5 cm from the wall: all free cells count
    assert len(hugging) and hugging[-1][0] > 5.0
    open_, _ = FrontierGuide(spec, clearance=0.0).path(states, 1.05, 2.05)
    assert len(open_) and open_[-1][0] > 5.0


def test_the_guide_is_a_pure_function_of_grid_and_pose() -> None:
    spec, states = _two_rooms()
    guide = FrontierGuide(spec)
    before = states.copy()
    first = guide(states, 2.55, 1.05, 0.3)
    for _ in range(3):
        np.testing.assert_array_equal(guide(states, 2.55, 1.05, 0.3), first)
    np.testing.assert_array_equal(states, before)
    assert first[0] ** 2 + first[1] ** 2 == pytest.approx(1.0, abs=1e-6)
    assert 0.0 <= first[2] <= 1.0


def test_mirroring_the_world_negates_the_bearing_sine() -> None:
    """The law the flip augmentation relies on: y -> -y turns the guide's bearing around."""
    spec, states = _two_rooms()
    ny = states.shape[0]
    mirrored_spec = GridSpec((0.0, -ny * RES), states.shape, RES)
    x, y, yaw = 2.55, 1.05, 0.4
    guide = FrontierGuide(spec)(states, x, y, yaw)
    mirrored = FrontierGuide(mirrored_spec)(states[::-1].copy(), x, -y, -yaw)
    np.testing.assert_allclose(mirrored, guide * np.array([1, -1, 1]), atol=0.05)


def test_bad_settings_and_grids_are_refused() -> None:
    spec, states = _corridor()
    with pytest.raises(ValueError, match="distance_scale"):
        FrontierGuide(spec, distance_scale=0.0)
    with pytest.raises(ValueError, match="shape"):
        FrontierGuide(spec)(states[:10], 1.0, 1.0, 0.0)
