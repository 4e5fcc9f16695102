"""distance_to_closed: exact Euclidean distances, the same wherever NumPy allocates."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.mapping.distance import distance_to_closed


def _brute_force(open_cells: np.ndarray) -> np.ndarray:
    closed = np.argwhere(~open_cells)
    rows, cols = np.indices(open_cells.shape)
    d2 = (rows[..., None] - closed[:, 0]) ** 2 + (cols[..., None] - closed[:, 1]) ** 2
    return np.sqrt(d2.min(axis=-1))


@settings(max_examples=30, deadline=None)
@given(st.integers(3, 40), st.integers(3, 40), st.floats(0.05, 0.5), st.integers(0, 2**31 - 1))
def test_distances_are_exact_euclidean(ny: int, nx: int, closed_share: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    open_cells = rng.random((ny, nx)) >= closed_share
    open_cells[0, 0] = False  # at least one closed cell
    np.testing.assert_allclose(distance_to_closed(open_cells), _brute_force(open_cells), atol=1e-4)


def test_result_does_not_depend_on_memory_alignment() -> None:
    # OpenCV's SIMD loop rounds unaligned output rows differently (one ulp in some cells), so a
    # fresh np.empty output made scripted flights differ between runs.
    rng = np.random.default_rng(0)
    open_cells = rng.random((91, 81)) >= 0.15
    reference = distance_to_closed(open_cells)
    assert reference.ctypes.data % 64 == 0 and reference.flags.c_contiguous
    padding = []
    for offset in range(0, 64):
        raw = np.empty(open_cells.size + 128, dtype=np.uint8)
        start = -raw.ctypes.data % 64 + offset
        shifted = raw[start : start + open_cells.size].reshape(open_cells.shape)
        shifted[...] = open_cells
        padding.append(np.empty(offset * 7 + 1, dtype=np.uint8))  # moves later allocations
        assert np.array_equal(distance_to_closed(shifted.view(bool)), reference)
