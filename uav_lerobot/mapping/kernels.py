"""Compiled inner loops of the map: the ray-fan update, the egocentric crop's gather and the
frontier guide's search.

All are numba functions (compiled on first use, cached on disk beside this file or, where that is
read-only, in numba's user cache). They take the arrays and precomputed scalars of
:class:`~uav_lerobot.mapping.grid.OccupancyGrid`,
:class:`~uav_lerobot.mapping.egocentric.EgocentricMapper` and
:class:`~uav_lerobot.mapping.frontier_guide.FrontierGuide`, whose docstrings define the results.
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


@numba.njit(cache=True, nogil=True)
def nearest_frontier_path(
    passable: np.ndarray,
    frontier: np.ndarray,
    start_row: int,
    start_col: int,
    min_dist2: int,
    dist: np.ndarray,
    parent: np.ndarray,
    touched: np.ndarray,
    entry_cell: np.ndarray,
    entry_next: np.ndarray,
    path: np.ndarray,
) -> int:
    """Shortest path (8-connected; a side step costs 2, a diagonal one 3) from cell
    ``(start_row, start_col)`` over the ``passable`` cells to the nearest ``frontier`` cell at
    least ``sqrt(min_dist2)`` cells from the start; write its flat cell indices, start first,
    into ``path`` and return its length (0 when no such frontier is reachable).

    Dial's bucket queue: the integer costs keep it exact and linear in the cells it reaches.
    ``passable`` and ``frontier`` are ``(ny, nx)`` bool; the start is always expanded, and
    frontier cells are goals even where they are not passable. Scratch buffers, of ``ny * nx``
    int64: ``dist`` (all -1, and all -1 again on return), ``parent``, ``touched``; and of
    ``8 * ny * nx + 1``: ``entry_cell``, ``entry_next``.
    """
    ny, nx = passable.shape
    start = start_row * nx + start_col
    heads = np.full(4, -1, np.int64)
    dist[start] = 0
    parent[start] = start
    touched[0] = start
    n_touched, n_entries, pending = 1, 1, 1
    entry_cell[0] = start
    entry_next[0] = -1
    heads[0] = 0
    d, goal = 0, -1
    while pending > 0 and goal < 0:
        e = heads[d % 4]
        heads[d % 4] = -1
        while e >= 0:
            cell = entry_cell[e]
            e = entry_next[e]
            pending -= 1
            if dist[cell] != d or goal >= 0:
                continue  # a stale entry: the cell was reached more cheaply
            cy, cx = cell // nx, cell % nx
            far = (cy - start_row) ** 2 + (cx - start_col) ** 2 >= min_dist2
            if cell != start and frontier[cy, cx] and far:
                goal = cell
                continue
            if cell != start and not passable[cy, cx]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= ny:
                    continue
                for dx in range(-1, 2):
                    x = cx + dx
                    if (dy == 0 and dx == 0) or x < 0 or x >= nx:
                        continue
                    if not (passable[y, x] or frontier[y, x]):
                        continue
                    f = y * nx + x
                    nd = d + (3 if dy != 0 and dx != 0 else 2)
                    if dist[f] >= 0 and dist[f] <= nd:
                        continue
                    if dist[f] < 0:
                        touched[n_touched] = f
                        n_touched += 1
                    dist[f] = nd
                    parent[f] = cell
                    entry_cell[n_entries] = f
                    entry_next[n_entries] = heads[nd % 4]
                    heads[nd % 4] = n_entries
                    n_entries += 1
                    pending += 1
        d += 1
    length = 0
    if goal >= 0:
        cell = goal
        while cell != start:
            path[length] = cell
            length += 1
            cell = parent[cell]
        path[length] = start
        length += 1
        path[:length] = path[:length][::-1].copy()
    for i in range(n_touched):
        dist[touched[i]] = -1
    return length


@numba.njit(cache=True, nogil=True)
def straight_leg_end(passable: np.ndarray, path: np.ndarray, length: int, skip: int) -> int:
    """The index of the last cell of ``path`` (``length`` flat cell indices into ``passable``'s
    grid, start first) before which every path cell is in line of sight from the start: the
    end of the path's first straight leg.

    A cell is in sight when every point of the segment between the two cell centres, sampled
    every half cell, lies in a ``passable`` cell, in the path's last cell, or within ``skip``
    cells (Chebyshev) of the start.
    """
    ny, nx = passable.shape
    sy, sx = path[0] // nx, path[0] % nx
    goal = path[length - 1]
    end = 0
    for k in range(1, length):
        ty, tx = path[k] // nx, path[k] % nx
        dy, dx = ty - sy, tx - sx
        samples = 2 * max(abs(dy), abs(dx))
        seen = True
        for i in range(1, samples + 1):
            fy = sy + dy * i / samples
            fx = sx + dx * i / samples
            y, x = int(fy + 0.5), int(fx + 0.5)
            if max(abs(y - sy), abs(x - sx)) <= skip or y * nx + x == goal:
                continue
            if not passable[y, x]:
                seen = False
                break
        if not seen:
            break
        end = k
    return end
