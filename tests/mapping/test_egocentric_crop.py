"""The egocentric crop: drone at the centre facing up, left on the left, quarter turns of yaw are
quarter turns of the crop, UNKNOWN outside the grid, AGENT under the footprint; one-hot encoding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.mapping import (
    CellState,
    EgocentricMapper,
    GridSpec,
    MapClass,
    explorable_mask,
    obstacle_mask,
    one_hot_map,
)
from uav_lerobot.scenes.schema import FloorPlan

SPEC = GridSpec((0.0, 0.0), (120, 160), 0.1)
MAPPER = EgocentricMapper(SPEC)
RNG_STATES = np.random.default_rng(7).integers(0, 3, SPEC.shape).astype(np.uint8)


def free_grid_with(*cells: tuple[float, float]) -> np.ndarray:
    """All FREE, OCCUPIED at the cells containing the given world points."""
    states = np.full(SPEC.shape, CellState.FREE, dtype=np.uint8)
    for x, y in cells:
        iy, ix = SPEC.world_to_cell(x, y)
        states[int(iy), int(ix)] = CellState.OCCUPIED
    return states


def test_footprint_is_agent_at_the_centre() -> None:
    big = GridSpec((0.0, 0.0), (200, 200), 0.1)
    mapper = EgocentricMapper(big)
    crop = mapper.crop(np.full(big.shape, CellState.FREE, dtype=np.uint8), 10.0, 10.0, 0.7)
    assert crop.shape == (64, 64) and crop.dtype == np.uint8
    rows, cols = mapper.agent_slices
    assert (rows, cols) == (slice(30, 34), slice(30, 34))  # 0.55 m square: 4 x 4 cells of 0.15 m
    assert (crop[rows, cols] == MapClass.AGENT).all()
    assert np.count_nonzero(crop == MapClass.AGENT) == 16
    assert (np.delete(np.delete(crop, np.s_[30:34], 0), np.s_[30:34], 1) == MapClass.FREE).all()


def test_ahead_is_up_and_left_is_left() -> None:
    x, y = 8.03, 6.03
    # Row 22 / column 22 of the crop: centre (32 - 22 - 0.5) * 0.15 = 1.425 m ahead / to the
    # left; row 31 / column 31: 0.075 m. Facing +y (north), ahead is +y and left is -x.
    ahead, on_left = (x - 0.075, y + 1.425), (x - 1.425, y + 0.075)
    crop = MAPPER.crop(free_grid_with(ahead, on_left), x, y, math.pi / 2)
    assert np.argwhere(crop == MapClass.OCCUPIED).tolist() == [[22, 31], [31, 22]]


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.0, 17.0),
    st.floats(-1.0, 13.0),
    st.floats(-2 * math.pi, 2 * math.pi),
    st.integers(1, 3),
)
def test_quarter_turn_of_yaw_is_a_quarter_turn_of_the_crop(
    x: float, y: float, yaw: float, quarters: int
) -> None:
    crop = MAPPER.crop(RNG_STATES, x, y, yaw)
    turned = MAPPER.crop(RNG_STATES, x, y, yaw + quarters * math.pi / 2)
    # Turning left by 90 degrees turns the world clockwise in the drone's view.
    assert (turned == np.rot90(crop, -quarters)).all()


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.0, 19.0), st.floats(-3.0, 15.0), st.floats(-math.pi, math.pi))
def test_crop_samples_the_world_cell_under_each_crop_cell_centre(
    x: float, y: float, yaw: float
) -> None:
    crop = MAPPER.crop(RNG_STATES, x, y, yaw)
    centres = (32 - np.arange(64) - 0.5) * 0.15
    fwd, left = np.meshgrid(centres, centres, indexing="ij")
    wx = x + fwd * math.cos(yaw) - left * math.sin(yaw)
    wy = y + fwd * math.sin(yaw) + left * math.cos(yaw)
    iy, ix = SPEC.world_to_cell(wx, wy)
    inside = SPEC.in_bounds(iy, ix)
    state = np.where(inside, RNG_STATES[iy.clip(0, SPEC.ny - 1), ix.clip(0, SPEC.nx - 1)], 0)
    expected = np.array([MapClass.UNKNOWN, MapClass.FREE, MapClass.OCCUPIED])[state]
    expected[30:34, 30:34] = MapClass.AGENT
    # Points within rounding of a cell edge may go either way.
    gx, gy = (wx - SPEC.origin[0]) / 0.1, (wy - SPEC.origin[1]) / 0.1
    near_edge = (np.abs(gx - np.rint(gx)) < 1e-4) | (np.abs(gy - np.rint(gy)) < 1e-4)
    assert (crop == expected)[~near_edge].all()


def test_outside_the_grid_is_unknown() -> None:
    crop = MAPPER.crop(free_grid_with(), 0.5, 0.5, 0.0)  # near the south-west corner, facing east
    assert (crop[35:, :] == MapClass.UNKNOWN).all()  # over 0.5 m behind: x < 0
    assert (crop[:, 35:] == MapClass.UNKNOWN).all()  # over 0.5 m to the right: y < 0
    assert (crop[:30, :30] == MapClass.FREE).all()  # ahead and to the left: inside the grid


def test_a_wall_ahead_shows_in_the_upper_half(
    tiny_plan: FloorPlan, tiny_spec: GridSpec, tiny_explorable: np.ndarray
) -> None:
    states = np.where(obstacle_mask(tiny_plan, tiny_spec), CellState.OCCUPIED, CellState.UNKNOWN)
    states[explorable_mask(tiny_plan, tiny_spec)] = CellState.FREE
    mapper = EgocentricMapper(tiny_spec)
    crop = mapper.crop(states.astype(np.uint8), 2.5, 3.0, math.pi / 2)  # 0.94 m from the north wall
    column = crop[:, 31]
    ahead = np.flatnonzero(column[:30] == MapClass.OCCUPIED)
    assert ahead.max() == 25  # row 25 spans 0.9-1.05 m ahead
    assert (column[26:30] == MapClass.FREE).all()
    assert (column[34:51] == MapClass.FREE).all()
    assert (column[51:53] == MapClass.OCCUPIED).all()  # the south wall, 3 m behind


def test_one_hot_map_has_one_channel_per_class() -> None:
    crop = MAPPER.crop(RNG_STATES, 8.0, 6.0, 1.0)
    hot = one_hot_map(crop)
    assert hot.shape == (4, 64, 64) and hot.dtype == np.float32
    assert (hot.sum(axis=0) == 1.0).all()
    assert (hot.argmax(axis=0) == crop).all()
    assert hot[MapClass.AGENT, 31, 31] == 1.0


def test_invalid_parameters_are_rejected() -> None:
    with pytest.raises(ValueError):
        EgocentricMapper(SPEC, size=0)
    with pytest.raises(ValueError, match="shape"):
        MAPPER.crop(np.zeros((5, 5), dtype=np.uint8), 1.0, 1.0, 0.0)
