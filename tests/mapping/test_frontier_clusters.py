"""Frontiers on hand-made grids: FREE cells 4-adjacent to UNKNOWN, 8-connected clusters."""

from __future__ import annotations

import numpy as np
import pytest

from uav_lerobot.mapping import CellState, GridSpec, frontier_clusters, frontier_mask

F, OCC, U = CellState.FREE, CellState.OCCUPIED, CellState.UNKNOWN


def grid(rows: list[str]) -> np.ndarray:
    """Build states from text, first line = highest iy ('.' free, '#' occupied, '?' unknown)."""
    code = {".": F, "#": OCC, "?": U}
    return np.array([[code[c] for c in row] for row in reversed(rows)], dtype=np.uint8)


def test_frontier_cells_are_free_with_an_unknown_4_neighbour() -> None:
    states = grid(
        [
            "..#??",
            "...??",
            ".....",
            "?....",
        ]
    )
    expected = (
        grid(
            [
                "?????",  # '.' marks a frontier cell below, '?' not
                "??.??",
                ".??..",
                "?.???",
            ]
        )
        == F
    )
    assert (frontier_mask(states) == expected).all()


def test_no_frontier_without_unknown_even_at_the_grid_border() -> None:
    assert not frontier_mask(np.full((6, 7), F, dtype=np.uint8)).any()
    diagonal_only = grid(["?#", "#."])  # the unknown cell touches the free one diagonally
    assert not frontier_mask(diagonal_only).any()


def test_clusters_are_8_connected_filtered_by_size_largest_first() -> None:
    mask = np.zeros((20, 30), dtype=bool)
    mask[2, 3:13] = True  # a 10-cell row
    mask[10 + np.arange(6), 20 + np.arange(6)] = True  # a 6-cell diagonal: one 8-connected cluster
    mask[15, 1:4] = True  # 3 cells: below min_size
    spec = GridSpec((-1.0, 2.0), mask.shape, 0.1)
    clusters = frontier_clusters(mask, spec, min_size=5)
    assert [c.size for c in clusters] == [10, 6]
    row, diag = clusters
    assert sorted(map(tuple, row.cells.tolist())) == [(2, ix) for ix in range(3, 13)]
    assert row.centroid == pytest.approx((-1.0 + 0.1 * 8.0, 2.0 + 0.1 * 2.5))
    assert diag.centroid == pytest.approx((-1.0 + 0.1 * 23.0, 2.0 + 0.1 * 13.0))
    assert [c.size for c in frontier_clusters(mask, spec, min_size=1)] == [10, 6, 3]
    assert frontier_clusters(np.zeros((4, 4), dtype=bool), spec) == []


def test_clusters_of_a_frontier_mask() -> None:
    states = np.full((40, 40), U, dtype=np.uint8)
    states[5:15, 5:15] = F  # explored square: its border ring is the frontier
    states[25:35, 25:35] = F
    states[25:35, 24] = OCC  # walled on the west side
    spec = GridSpec((0.0, 0.0), states.shape, 0.1)
    sizes = [c.size for c in frontier_clusters(frontier_mask(states), spec)]
    assert sizes == [36, 36 - 8]  # 10x10 ring = 36 cells; the walled side keeps 2 corners
