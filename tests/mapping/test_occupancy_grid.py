"""GridSpec geometry and the ray-fan update of OccupancyGrid: freeing, hits, counting, coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.mapping import CellState, GridSpec, OccupancyGrid
from uav_lerobot.scenes.schema import FloorPlan

OPEN_SPEC = GridSpec((0.0, 0.0), (240, 240), 0.1)
HALF_CELL = 0.05
ROUNDING = 1e-5  # m, bound on the deviation of fixed-point ray samples


def open_grid() -> OccupancyGrid:
    """A 24 x 24 m grid where every cell is explorable."""
    return OccupancyGrid(OPEN_SPEC, np.ones(OPEN_SPEC.shape, dtype=bool))


def chord_lengths(
    spec: GridSpec,
    x: float,
    y: float,
    angle: float,
    length: float,
    cells: np.ndarray,
    grow: float = 0.0,
) -> np.ndarray:
    """Length of the segment from (x, y) along ``angle`` inside each cell ``(iy, ix)``, the cells
    grown by ``grow`` metres on every side (shrunk if negative); negative when it misses."""
    dx, dy = math.cos(angle), math.sin(angle)
    x0, y0 = spec.origin
    res = spec.resolution
    lo = np.zeros(len(cells))
    hi = np.full(len(cells), length)
    for d, p, edge in ((dx, x, x0 + cells[:, 1] * res), (dy, y, y0 + cells[:, 0] * res)):
        a, b = edge - grow, edge + res + grow
        if abs(d) < 1e-12:
            hi = np.where((a <= p) & (p < b), hi, -1.0)
            continue
        t1, t2 = (a - p) / d, (b - p) / d
        lo = np.maximum(lo, np.minimum(t1, t2))
        hi = np.minimum(hi, np.maximum(t1, t2))
    return hi - lo


# ---------------------------------------------------------------- GridSpec


def test_for_plan_covers_bounds_plus_margin_on_snapped_edges(tiny_plan: FloorPlan) -> None:
    spec = GridSpec.for_plan(tiny_plan, resolution=0.1, margin=0.5)
    b = tiny_plan.bounds
    x0, y0 = spec.origin
    assert x0 <= b.x0 - 0.5 < x0 + 0.1 and y0 <= b.y0 - 0.5 < y0 + 0.1
    assert x0 + spec.nx * 0.1 >= b.x1 + 0.5 - 1e-9 and y0 + spec.ny * 0.1 >= b.y1 + 0.5 - 1e-9
    assert abs(x0 / 0.1 - round(x0 / 0.1)) < 1e-9 and abs(y0 / 0.1 - round(y0 / 0.1)) < 1e-9


def test_layout_is_iy_ix_with_iy_growing_north() -> None:
    spec = GridSpec((-1.0, 2.0), (30, 50), 0.2)
    iy, ix = spec.world_to_cell(np.array([-1.0, -0.79, -1.0]), np.array([2.0, 2.0, 2.41]))
    assert iy.tolist() == [0, 0, 2] and ix.tolist() == [0, 1, 0]
    xs, ys = spec.cell_centers()
    assert xs.shape == ys.shape == (30, 50)
    assert xs[0, 1] - xs[0, 0] == pytest.approx(0.2) and ys[1, 0] - ys[0, 0] == pytest.approx(0.2)
    assert (xs[0, 0], ys[0, 0]) == pytest.approx((-0.9, 2.1))
    assert spec.in_bounds(np.array([-1, 0, 29, 30]), np.array([0, 49, 0, 0])).tolist() == [
        False,
        True,
        True,
        False,
    ]


@given(st.floats(-1.0, 18.9, allow_nan=False), st.floats(-1.0, 18.9, allow_nan=False))
def test_world_to_cell_finds_the_cell_whose_square_contains_the_point(x: float, y: float) -> None:
    spec = GridSpec((-1.0, -1.0), (200, 200), 0.1)
    iy, ix = spec.world_to_cell(x, y)
    cx, cy = spec.cell_to_world(iy, ix)
    assert abs(x - cx) <= 0.05 + 1e-9 and abs(y - cy) <= 0.05 + 1e-9


# ---------------------------------------------------------------- single rays


def test_ray_into_a_wall_frees_up_to_it_and_marks_the_hit_occupied(
    tiny_spec: GridSpec, tiny_explorable: np.ndarray, tiny_caster
) -> None:
    grid = OccupancyGrid(tiny_spec, tiny_explorable)
    x, y = 2.55, 2.05  # a cell centre in the office; the north wall's face is at y = 3.94
    angles = np.array([math.pi / 2])
    ranges, hits = tiny_caster.cast(x, y, angles)
    assert hits[0] and ranges[0] == pytest.approx(3.94 - y)
    new = grid.integrate_rays(x, y, angles, ranges, hits)

    iy0, ix = (int(v) for v in tiny_spec.world_to_cell(x, y))
    iy_hit = int(tiny_spec.world_to_cell(x, 3.94)[0])
    states = grid.states
    assert (states[iy0:iy_hit, ix] == CellState.FREE).all()
    assert states[iy_hit, ix] == CellState.OCCUPIED
    assert (states[iy_hit + 1 :, ix] == CellState.UNKNOWN).all()
    assert np.count_nonzero(states) == iy_hit - iy0 + 1  # nothing off the ray's column
    assert (
        new == np.count_nonzero(tiny_explorable[iy0 : iy_hit + 1, ix]) == grid.observed_explorable
    )


def test_ray_without_hit_frees_exactly_max_range() -> None:
    grid = open_grid()
    x = y = 10.05  # a cell centre: cardinal rays run along cell centres
    angles = np.array([0.0, math.pi / 2, math.pi, 3 * math.pi / 2])
    new = grid.integrate_rays(x, y, angles, np.full(4, 4.0), np.zeros(4, dtype=bool))
    iy, ix = (int(v) for v in OPEN_SPEC.world_to_cell(x, y))
    states = grid.states
    assert (states[iy, ix - 40 : ix + 41] == CellState.FREE).all()  # 4.0 m = 40 cells each way
    assert (states[iy - 40 : iy + 41, ix] == CellState.FREE).all()
    assert states[iy, ix + 41] == states[iy, ix - 41] == CellState.UNKNOWN
    assert states[iy + 41, ix] == states[iy - 41, ix] == CellState.UNKNOWN
    assert new == np.count_nonzero(states) == 1 + 4 * 40


def test_ranges_beyond_max_range_are_clipped() -> None:
    grid = open_grid()
    grid.integrate_rays(10.05, 10.05, np.array([0.0]), np.array([9.0]), np.array([False]))
    assert np.count_nonzero(grid.states) == 41
    grid.reset()
    grid.integrate_rays(10.05, 10.05, np.array([0.0]), np.array([9.0]), np.array([False]), 2.0)
    assert np.count_nonzero(grid.states) == 21


def test_free_rays_never_overwrite_occupied_cells_but_hits_overwrite_free() -> None:
    grid = open_grid()
    x = y = 10.05
    east = np.array([0.0])
    grid.integrate_rays(x, y, east, np.array([1.0]), np.array([True]))  # hit 10 cells east
    iy, ix = (int(v) for v in OPEN_SPEC.world_to_cell(x, y))
    assert grid.states[iy, ix + 10] == CellState.OCCUPIED
    assert grid.integrate_rays(x, y, east, np.array([4.0]), np.array([False])) == 30
    assert grid.states[iy, ix + 10] == CellState.OCCUPIED
    assert grid.integrate_rays(x, y, east, np.array([0.5]), np.array([True])) == 0
    assert grid.states[iy, ix + 5] == CellState.OCCUPIED
    assert grid.observed_explorable == 41


@settings(max_examples=200, deadline=None)
@given(
    st.floats(4.5, 19.5),
    st.floats(4.5, 19.5),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 4.0),
    st.booleans(),
)
def test_a_ray_marks_the_cells_it_crosses_and_only_those(
    x: float, y: float, angle: float, length: float, hit: bool
) -> None:
    """Every cell the segment crosses over at least half a cell is marked (no skipping); every
    marked cell touches the segment (nothing beyond the end); only the end cell of a hit is
    OCCUPIED. Up to rounding: the fixed-point samples may stray by 1e-5 m."""
    grid = open_grid()
    new = grid.integrate_rays(x, y, np.array([angle]), np.array([length]), np.array([hit]))
    iy0, ix0 = (int(v) for v in OPEN_SPEC.world_to_cell(x, y))
    window = np.array(
        [(iy, ix) for iy in range(iy0 - 42, iy0 + 43) for ix in range(ix0 - 42, ix0 + 43)]
    )
    marked = grid.states[window[:, 0], window[:, 1]] != CellState.UNKNOWN
    crossed = chord_lengths(OPEN_SPEC, x, y, angle, length, window, grow=-ROUNDING)
    touched = chord_lengths(OPEN_SPEC, x, y, angle, length, window, grow=ROUNDING)
    assert marked[crossed >= HALF_CELL + ROUNDING].all()
    assert (touched[marked] >= 0).all()
    assert new == np.count_nonzero(grid.states) == np.count_nonzero(marked)
    occupied = np.argwhere(grid.states == CellState.OCCUPIED)
    assert len(occupied) == int(hit)
    if hit:  # the end point lies in the occupied cell (to rounding)
        end = np.array([x + length * math.cos(angle), y + length * math.sin(angle)])
        corner = np.array(OPEN_SPEC.origin) + occupied[0][::-1] * OPEN_SPEC.resolution
        assert (end >= corner - ROUNDING).all()
        assert (end <= corner + OPEN_SPEC.resolution + ROUNDING).all()


# ---------------------------------------------------------------- counting and coverage


@st.composite
def scans(draw: st.DrawFn) -> list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]]:
    """A few random fans from random points of the tiny floor (ranges and hits arbitrary)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    out = []
    for _ in range(draw(st.integers(1, 6))):
        n = draw(st.integers(1, 64))
        x, y = rng.uniform(0.2, 8.8), rng.uniform(0.2, 3.8)
        angles = rng.uniform(-2 * math.pi, 2 * math.pi, n)
        out.append((x, y, angles, rng.uniform(0.0, 5.0, n), rng.random(n) < 0.6))
    return out


@settings(max_examples=60, deadline=None)
@given(scans())
def test_new_cells_are_counted_once_and_coverage_never_decreases(
    tiny_spec: GridSpec, tiny_explorable: np.ndarray, scan_list
) -> None:
    grid = OccupancyGrid(tiny_spec, tiny_explorable)
    total = 0
    previous = grid.states.copy()
    for x, y, angles, ranges, hits in scan_list:
        coverage = grid.coverage
        new = grid.integrate_rays(x, y, angles, ranges, hits)
        total += new
        states = grid.states
        observed = np.count_nonzero(tiny_explorable & (states != CellState.UNKNOWN))
        changed = tiny_explorable & (previous == CellState.UNKNOWN) & (states != CellState.UNKNOWN)
        assert new == np.count_nonzero(changed)
        assert total == grid.observed_explorable == observed
        assert grid.coverage >= coverage
        assert grid.coverage == pytest.approx(observed / np.count_nonzero(tiny_explorable))
        assert (states[previous == CellState.OCCUPIED] == CellState.OCCUPIED).all()
        assert (states[previous == CellState.FREE] != CellState.UNKNOWN).all()
        previous = states.copy()


def test_coverage_reaches_one_when_scanning_from_everywhere(
    tiny_spec: GridSpec, tiny_explorable: np.ndarray, tiny_caster
) -> None:
    grid = OccupancyGrid(tiny_spec, tiny_explorable)
    angles = np.linspace(0.0, 2 * math.pi, 360, endpoint=False)
    for iy, ix in np.argwhere(tiny_explorable)[::7]:
        x, y = (float(v) for v in tiny_spec.cell_to_world(iy, ix))
        ranges, hits = tiny_caster.cast(x, y, angles)
        for part in range(0, 360, 60):
            sl = slice(part, part + 60)
            grid.integrate_rays(x, y, angles[sl], ranges[sl], hits[sl])
    assert grid.coverage == 1.0
    assert grid.observed_explorable == grid.total_explorable
    grid.reset()
    assert grid.coverage == 0.0 and not grid.states.any()


def test_states_view_is_read_only_and_inputs_are_checked(tiny_spec: GridSpec) -> None:
    grid = OccupancyGrid(tiny_spec, np.ones(tiny_spec.shape, dtype=bool))
    with pytest.raises(ValueError):
        grid.states[0, 0] = CellState.FREE
    one = np.array([0.0])
    with pytest.raises(ValueError, match="outside the grid"):
        grid.integrate_rays(-5.0, 1.0, one, one, np.array([False]))
    with pytest.raises(ValueError, match="exceeds"):
        grid.integrate_rays(1.0, 1.0, one, one, np.array([False]), max_range=5.0)
    with pytest.raises(ValueError, match="shape"):
        OccupancyGrid(tiny_spec, np.ones((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="no cell"):
        OccupancyGrid(tiny_spec, np.zeros(tiny_spec.shape, dtype=bool))
