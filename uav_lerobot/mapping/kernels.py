"""Compiled inner loops of the map: the ray-fan update and the egocentric crop's gather.

Both are numba functions (compiled on first use, cached on disk beside this file or, where that is
read-only, in numba's user cache). They take the arrays and precomputed scalars of
:class:`~uav_lerobot.mapping.grid.OccupancyGrid` and
:class:`~uav_lerobot.mapping.egocentric.EgocentricMapper`, whose docstrings define the results.
Their integer arithmetic is the fixed point the NumPy versions used before them, so the maps, and
every dataset recorded with them, stay bit for bit the same (docs/mapping.md, "Performance").
"""

from __future__ import annotations

import numba
import numpy as np

# Cell state codes (uav_lerobot.mapping.cells.CellState), as literals the compiler folds.
_UNKNOWN, _FREE, _OCCUPIED = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def _end_cell(c: float, s: float, r_cells: float, gx: float, gy: float, width: int) -> int:
    """Flat index of the cell holding a ray's end point ``(gx, gy) + r_cells * (c, s)``."""
    return int(s * r_cells + gy) * width + int(c * r_cells + gx)


@numba.njit(cache=True, nogil=True)
def trace_ray_fan(
    buf: np.ndarray,
    explorable: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    ranges: np.ndarray,
    hits: np.ndarray,
    max_range: float,
    gx: float,
    gy: float,
    inv_step: float,
    inv_resolution: float,
    half: float,
    bits: int,
    width: int,
    n_samples: int,
) -> int:
    """Mark a ray fan in the padded flat state buffer ``buf``; return the new explorable cells.

    ``(gx, gy)`` is the origin in padded cell units. Ray ``i`` has direction ``(cos[i], sin[i])``
    and range ``ranges[i]`` clipped to ``[0, max_range]``; its samples ``k = 0 .. min(j,
    n_samples - 1)``, ``j = floor(range * inv_step)``, lie at ``k`` half cells in int32 fixed
    point with ``bits`` fractional bits (``half = 2 ** (bits - 1)``). Every hit end cell becomes
    OCCUPIED first; then UNKNOWN samples, and the end cells of rays without a hit, become FREE.
    """
    fx = int(gx * 2 * half)
    fy = int(gy * 2 * half)
    n = ranges.shape[0]
    r = np.empty(n)
    for i in range(n):
        r[i] = min(max(ranges[i], 0.0), max_range)
    count = 0
    for i in range(n):
        if hits[i]:
            e = _end_cell(cos[i], sin[i], r[i] * inv_resolution, gx, gy, width)
            if buf[e] == _UNKNOWN and explorable[e]:
                count += 1
            buf[e] = _OCCUPIED
    for i in range(n):
        last = min(int(r[i] * inv_step), n_samples - 1)
        step_x = np.int32(cos[i] * half)
        step_y = np.int32(sin[i] * half)
        for k in range(last + 1):
            f = ((k * step_y + fy) >> bits) * width + ((k * step_x + fx) >> bits)
            if buf[f] == _UNKNOWN:
                buf[f] = _FREE
                if explorable[f]:
                    count += 1
        if not hits[i]:
            e = _end_cell(cos[i], sin[i], r[i] * inv_resolution, gx, gy, width)
            if buf[e] == _UNKNOWN:
                buf[e] = _FREE
                if explorable[e]:
                    count += 1
    return count


@numba.njit(cache=True, nogil=True)
def gather_crop(
    states: np.ndarray,
    offsets: np.ndarray,
    cos: float,
    sin: float,
    base_x: float,
    base_y: float,
    quarters: int,
    bits: int,
    row0: int,
    col0: int,
    state_to_class: np.ndarray,
    out: np.ndarray,
) -> None:
    """Fill ``out`` (``(n, n)`` uint8) with the map classes of a rotated crop of ``states``.

    Crop cell ``(r, c)`` samples the window cell at ``forward[r] + left[c]`` (fixed point, ``bits``
    fractional bits), ``forward[i] = (offsets[i] * cos + base_x, offsets[i] * sin + base_y)`` and
    ``left[i] = (-offsets[i] * sin, offsets[i] * cos)``, with the two vectors swapped and reversed
    for ``quarters`` (0-3) quarter turns of yaw. The window's cell ``(0, 0)`` is the grid's
    ``(row0, col0)``; samples outside the grid read UNKNOWN.
    """
    n = offsets.shape[0]
    fwd_x = np.empty(n, np.int64)
    fwd_y = np.empty(n, np.int64)
    left_x = np.empty(n, np.int64)
    left_y = np.empty(n, np.int64)
    for i in range(n):
        fwd_x[i] = np.int32(offsets[i] * cos + base_x)
        fwd_y[i] = np.int32(offsets[i] * sin + base_y)
        left_x[i] = np.int32(offsets[i] * -sin)
        left_y[i] = np.int32(offsets[i] * cos)
    ny, nx = states.shape
    unknown = state_to_class[_UNKNOWN]
    for r in range(n):
        for c in range(n):
            if quarters == 0:
                px, py = fwd_x[r] + left_x[c], fwd_y[r] + left_y[c]
            elif quarters == 1:
                px, py = left_x[r] + fwd_x[n - 1 - c], left_y[r] + fwd_y[n - 1 - c]
            elif quarters == 2:
                px, py = fwd_x[n - 1 - r] + left_x[n - 1 - c], fwd_y[n - 1 - r] + left_y[n - 1 - c]
            else:
                px, py = left_x[n - 1 - r] + fwd_x[c], left_y[n - 1 - r] + fwd_y[c]
            wx = (px >> bits) + col0
            wy = (py >> bits) + row0
            if 0 <= wx < nx and 0 <= wy < ny:
                out[r, c] = state_to_class[states[wy, wx]]
            else:
                out[r, c] = unknown
