"""The frontier guide: where the drone's own map says the nearest unexplored space is.

The egocentric map is a 9.6 m window, so once the space around the drone is mapped nothing in the
thesis's observations says which way the unexplored rest of the floor lies. The guide reads it off
the whole world grid the drone has built (never the floor plan): a shortest-path search from the
drone's cell over free cells clear of walls finds the nearest frontier (a free cell next to an
unknown one, pin-holes between rays filled first) at least ``min_range`` away. The guide points
along the path's first straight leg: at the farthest path cell up to which the whole path is in
line of sight (through cells clear of walls), which takes the grid's 45-degree staircase out of the
bearing.

It is three numbers in [-1, 1] in the drone's frame: ``cos`` and ``sin`` of that leg's bearing
(positive ``sin``: to the left), and the path's length (the leg, then the rest of the path)
divided by ``distance_scale``, clipped to 1. When no frontier is reachable it is ``(0, 0, 1)``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.frontiers import frontier_mask, planning_states
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.mapping.kernels import nearest_frontier_path, straight_leg_end

#: Path length (m) that the guide's distance reads as 1.
DISTANCE_SCALE = 15.0
#: The guide when no frontier is reachable: no bearing, as far as it reads.
NO_FRONTIER = np.array([0.0, 0.0, 1.0], dtype=np.float32)


class FrontierGuide:
    """Computes the frontier guide (module docstring) on a world grid of geometry ``spec``.

    Args:
        spec: the world grid's geometry.
        min_range: frontiers nearer than this (m) are passed over, so the cells the drone has
            just left unseen under itself do not hold the guide.
        clearance: the search keeps at least this far (m) from OCCUPIED cells, unless the drone
            is itself closer to one than that: then it searches over all free cells.
        distance_scale: path length (m) that reads 1.
    """

    def __init__(
        self,
        spec: GridSpec,
        min_range: float = 0.5,
        clearance: float = 0.2,
        distance_scale: float = DISTANCE_SCALE,
    ) -> None:
        if min_range < 0 or clearance < 0 or distance_scale <= 0:
            raise ValueError(
                "need min_range >= 0, clearance >= 0 and distance_scale > 0; got "
                f"{min_range}, {clearance}, {distance_scale}"
            )
        self.spec = spec
        self.min_range = min_range
        self.distance_scale = distance_scale
        radius = math.ceil(clearance / spec.resolution)
        self._radius = radius
        self._inflate = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
            if radius
            else None
        )
        self._min_dist2 = math.ceil((min_range / spec.resolution) ** 2)
        self._scratch: tuple[np.ndarray, ...] | None = None  # the search's, made on first use

    def _buffers(self) -> tuple[np.ndarray, ...]:
        """The search's scratch buffers (``nearest_frontier_path``'s), then the path."""
        if self._scratch is None:
            cells = self.spec.shape[0] * self.spec.shape[1]
            self._scratch = (
                np.full(cells, -1, dtype=np.int64),  # dist
                np.empty(cells, dtype=np.int64),  # parent
                np.empty(cells, dtype=np.int64),  # touched
                np.empty(8 * cells + 1, dtype=np.int64),  # entry_cell
                np.empty(8 * cells + 1, dtype=np.int64),  # entry_next
                np.empty(cells, dtype=np.int64),  # path
            )
        return self._scratch

    def path(self, states: np.ndarray, x: float, y: float) -> tuple[np.ndarray, int]:
        """The search's path from the drone at ``(x, y)`` to the nearest frontier: ``(n, 2)``
        float64 world ``(x, y)`` of its cell centres, drone's cell first (empty when there is
        none), and the index of the last cell of its first straight leg."""
        spec = self.spec
        if states.shape != spec.shape:
            raise ValueError(f"states have shape {states.shape}, the grid is {spec.shape}")
        grid = planning_states(states)
        passable = grid == int(CellState.FREE)
        frontier = frontier_mask(grid)
        iy, ix = (int(i) for i in spec.world_to_cell(x, y))
        if self._inflate is not None:
            occupied = (grid == int(CellState.OCCUPIED)).view(np.uint8)
            near_wall = cv2.dilate(occupied, self._inflate, borderType=cv2.BORDER_CONSTANT)
            if not near_wall[iy, ix]:
                passable &= ~near_wall.view(bool)
        buffers = self._buffers()
        path = buffers[-1]
        length = nearest_frontier_path(passable, frontier, iy, ix, self._min_dist2, *buffers)
        if length == 0:
            return np.empty((0, 2)), 0
        leg = straight_leg_end(passable, path, length, self._radius)
        rows, cols = np.divmod(path[:length], spec.shape[1])
        wx, wy = spec.cell_to_world(rows, cols)
        return np.stack((wx, wy), axis=1), leg

    def __call__(self, states: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
        """The guide, ``(3,)`` float32, for a drone at ``(x, y)`` heading ``yaw`` (rad) on the
        grid ``states`` (``(ny, nx)`` CellState codes)."""
        path, leg = self.path(states, x, y)
        if len(path) == 0:
            return NO_FRONTIER.copy()
        wx, wy = path[leg]
        rest = np.hypot(*np.diff(path[leg:], axis=0).T).sum()
        length = math.hypot(wx - x, wy - y) + float(rest)
        bearing = math.atan2(wy - y, wx - x) - yaw
        return np.array(
            [math.cos(bearing), math.sin(bearing), min(length / self.distance_scale, 1.0)],
            dtype=np.float32,
        )
