"""The world occupancy grid: its geometry (:class:`GridSpec`) and the ray-fan update.

Arrays are indexed ``[iy, ix]``: ``iy`` grows with world y (north), ``ix`` with world x (east).
Cell ``(iy, ix)`` covers ``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res, y0 + (iy+1)*res)``.
See docs/mapping.md for the conventions and the performance figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.kernels import trace_ray_fan
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.sim.spec import DEFAULT_CAMERA

# Plain ints: comparing arrays with IntEnum members takes a slow path in NumPy.
_UNKNOWN = int(CellState.UNKNOWN)


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a world grid: lower-left corner of cell (0, 0), ``(ny, nx)``, cell size (m)."""

    origin: tuple[float, float]
    shape: tuple[int, int]
    resolution: float = 0.1

    def __post_init__(self) -> None:
        if self.resolution <= 0:
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        if len(self.shape) != 2 or min(self.shape) < 1:
            raise ValueError(f"shape must be (ny, nx) with positive sizes, got {self.shape}")

    @classmethod
    def for_plan(cls, plan: FloorPlan, resolution: float = 0.1, margin: float = 0.5) -> GridSpec:
        """A grid covering ``plan.bounds`` plus ``margin`` on every side, cell edges snapped to
        multiples of ``resolution``."""
        b = plan.bounds
        ix0 = math.floor((b.x0 - margin) / resolution)
        iy0 = math.floor((b.y0 - margin) / resolution)
        ix1 = math.ceil((b.x1 + margin) / resolution)
        iy1 = math.ceil((b.y1 + margin) / resolution)
        origin = (round(ix0 * resolution, 9), round(iy0 * resolution, 9))
        return cls(origin, (iy1 - iy0, ix1 - ix0), resolution)

    @property
    def ny(self) -> int:
        """Number of rows (cells along y)."""
        return self.shape[0]

    @property
    def nx(self) -> int:
        """Number of columns (cells along x)."""
        return self.shape[1]

    def world_to_cell(
        self, x: np.ndarray | float, y: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(iy, ix)`` of the cells containing the points (vectorised, not clipped:
        use :meth:`in_bounds` for points that may lie outside the grid)."""
        x0, y0 = self.origin
        ix = np.floor((np.asarray(x, dtype=np.float64) - x0) / self.resolution).astype(np.intp)
        iy = np.floor((np.asarray(y, dtype=np.float64) - y0) / self.resolution).astype(np.intp)
        return iy, ix

    def in_bounds(self, iy: np.ndarray | int, ix: np.ndarray | int) -> np.ndarray:
        """Whether cell indices lie inside the grid (vectorised)."""
        iy, ix = np.asarray(iy), np.asarray(ix)
        return (iy >= 0) & (iy < self.ny) & (ix >= 0) & (ix < self.nx)

    def cell_to_world(
        self, iy: np.ndarray | float, ix: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates ``(x, y)`` of cell centres; fractional indices are allowed."""
        x0, y0 = self.origin
        x = x0 + (np.asarray(ix, dtype=np.float64) + 0.5) * self.resolution
        y = y0 + (np.asarray(iy, dtype=np.float64) + 0.5) * self.resolution
        return x, y

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of every cell centre, two ``(ny, nx)`` arrays."""
        iy, ix = np.meshgrid(np.arange(self.ny), np.arange(self.nx), indexing="ij")
        return self.cell_to_world(iy, ix)


class OccupancyGrid:
    """World occupancy grid at flight height, updated from the camera's 2-D ray fan.

    ``explorable`` is the ``(ny, nx)`` boolean mask of cells that count for coverage (see
    :func:`uav_lerobot.mapping.explorable.explorable_mask`). ``max_range`` bounds every ray.

    Internally the states live in a padded buffer (a border of unknown cells wider than
    ``max_range``) so rays need no bounds checks; :attr:`states` is a read-only view of the grid.
    """

    def __init__(
        self, spec: GridSpec, explorable: np.ndarray, max_range: float = DEFAULT_CAMERA.max_range
    ) -> None:
        explorable = np.asarray(explorable, dtype=bool)
        if explorable.shape != spec.shape:
            raise ValueError(f"explorable mask has shape {explorable.shape}, grid is {spec.shape}")
        total = int(np.count_nonzero(explorable))
        if total == 0:
            raise ValueError("the explorable mask has no cell")
        if max_range <= 0:
            raise ValueError(f"max_range must be > 0, got {max_range}")
        self.spec = spec
        self.max_range = float(max_range)
        self.total_explorable = total
        self._step = spec.resolution / 2  # ray sampling step: half a cell
        n_samples = math.ceil(self.max_range / self._step - 1e-9)
        self._pad = n_samples // 2 + 2
        p = self._pad
        self._width = spec.nx + 2 * p
        height = spec.ny + 2 * p
        # Ray samples are int32 fixed point with as many fractional bits as the grid allows.
        self._bits = min(22, 30 - max(self._width, height).bit_length())
        if self._bits < 12 or height * self._width >= 1 << 31:
            raise ValueError(f"grid {spec.shape} is too large for int32 ray arithmetic")
        self._buf = np.zeros(height * self._width, dtype=np.uint8)
        self._explorable = np.zeros(height * self._width, dtype=bool)
        self._explorable.reshape(height, self._width)[p : p + spec.ny, p : p + spec.nx] = explorable
        self._n_samples = n_samples
        self._observed = 0
        grid = self._buf.reshape(height, self._width)[p : p + spec.ny, p : p + spec.nx]
        grid.flags.writeable = False
        self._states = grid
        ex_view = self._explorable.reshape(height, self._width)[p : p + spec.ny, p : p + spec.nx]
        ex_view.flags.writeable = False
        self._explorable_view = ex_view

    @property
    def states(self) -> np.ndarray:
        """``(ny, nx)`` uint8 :class:`CellState` codes (read-only view, updated in place)."""
        return self._states

    @property
    def explorable(self) -> np.ndarray:
        """``(ny, nx)`` boolean mask of the cells that count for coverage (read-only)."""
        return self._explorable_view

    @property
    def observed_explorable(self) -> int:
        """Number of explorable cells that are FREE or OCCUPIED."""
        return self._observed

    @property
    def coverage(self) -> float:
        """Observed explorable cells over all explorable cells, in [0, 1]."""
        return self._observed / self.total_explorable

    def reset(self) -> None:
        """Forget everything: all cells UNKNOWN, coverage 0."""
        self._buf.fill(_UNKNOWN)
        self._observed = 0

    def integrate_rays(
        self,
        x: float,
        y: float,
        world_angles: np.ndarray,
        ranges: np.ndarray,
        hits: np.ndarray,
        max_range: float = DEFAULT_CAMERA.max_range,
    ) -> int:
        """Integrate a fan of rays cast from ``(x, y)``; return the newly observed explorable cells.

        Ray ``i`` leaves at world angle ``world_angles[i]`` (rad, counter-clockwise from +x) and
        ends at ``min(ranges[i], max_range)``. UNKNOWN cells sampled along the ray (every half
        cell) before its end become FREE (FREE and OCCUPIED cells are left alone); the end cell
        becomes OCCUPIED if ``hits[i]``, else FREE like the rest of the ray. Cells beyond the end
        are untouched. The return value counts each explorable cell that went from UNKNOWN to
        FREE or OCCUPIED once, whatever the number of rays crossing it.
        """
        if max_range > self.max_range:
            raise ValueError(f"max_range {max_range} exceeds the grid's {self.max_range}")
        spec = self.spec
        gx = (x - spec.origin[0]) / spec.resolution
        gy = (y - spec.origin[1]) / spec.resolution
        if not (0.0 <= gx < spec.nx and 0.0 <= gy < spec.ny):
            raise ValueError(f"ray origin ({x}, {y}) lies outside the grid")
        angles = np.asarray(world_angles, dtype=np.float64)
        count = trace_ray_fan(
            self._buf,
            self._explorable,
            np.cos(angles),
            np.sin(angles),
            np.asarray(ranges, dtype=np.float64),
            np.asarray(hits, dtype=bool),
            float(max_range),
            gx + self._pad,
            gy + self._pad,
            1.0 / self._step,
            1.0 / spec.resolution,
            float(1 << (self._bits - 1)),
            self._bits,
            self._width,
            self._n_samples,
        )
        self._observed += count
        return count
