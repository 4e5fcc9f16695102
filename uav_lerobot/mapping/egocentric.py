"""The egocentric, heading-aligned map that policies see.

The crop is ``size x size`` cells of ``cell`` metres (default 64 x 0.15 m = 9.6 m across), centred
on the drone, which faces UP: row 0 is the farthest ahead, column 0 the farthest to the drone's
left. Crop cell ``(r, c)`` has its centre at ``forward = (size/2 - r - 0.5) * cell`` and
``left = (size/2 - c - 0.5) * cell`` in the drone's frame and takes the class of the world cell
containing that point (nearest-neighbour, positions in fixed point to ~1e-6 of a cell); points
outside the world grid are UNKNOWN, and the cells whose centres lie under the drone's footprint
are AGENT.
"""

from __future__ import annotations

import math

import numpy as np

from uav_lerobot.mapping.cells import NUM_MAP_CLASSES, CellState, MapClass, crop_cell_centres
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.mapping.kernels import gather_crop
from uav_lerobot.sim.spec import DEFAULT_DRONE

#: Map class of each cell state (indexed by :class:`CellState` code).
_STATE_TO_CLASS = np.full(256, MapClass.UNKNOWN, dtype=np.uint8)
_STATE_TO_CLASS[CellState.UNKNOWN] = MapClass.UNKNOWN
_STATE_TO_CLASS[CellState.FREE] = MapClass.FREE
_STATE_TO_CLASS[CellState.OCCUPIED] = MapClass.OCCUPIED


class EgocentricMapper:
    """Cuts heading-aligned crops out of a world grid of geometry ``spec`` (module docstring).

    Offsets are precomputed, so a call is one compiled loop
    (:func:`~uav_lerobot.mapping.kernels.gather_crop`) that rotates two offset vectors and reads
    each crop cell's class from the grid. A mapper holds no per-call state.
    """

    def __init__(
        self,
        spec: GridSpec,
        size: int = 64,
        cell: float = 0.15,
        drone_half: tuple[float, float] = (DEFAULT_DRONE.half_size[0], DEFAULT_DRONE.half_size[1]),
    ) -> None:
        if size < 1 or cell <= 0:
            raise ValueError(f"need size >= 1 and cell > 0, got {size}, {cell}")
        self.spec = spec
        self.size = size
        self.cell = cell
        # Window of world cells around the drone that holds every sample of any rotation.
        self._radius = math.ceil(size / 2 * cell * math.sqrt(2) / spec.resolution) + 2
        side = 2 * self._radius + 1
        # Sample positions are int32 fixed point in the window's frame.
        self._bits = 30 - side.bit_length()
        self._fixed_one = float(1 << self._bits)
        centres = crop_cell_centres(size, cell)  # forward of rows = left of columns
        self._offsets = centres / spec.resolution * self._fixed_one  # world cells, fixed point
        half_forward, half_left = drone_half
        rows = np.flatnonzero(np.abs(centres) <= half_forward + 1e-9)
        cols = np.flatnonzero(np.abs(centres) <= half_left + 1e-9)
        self._agent = (
            slice(rows[0], rows[-1] + 1) if rows.size else slice(0, 0),
            slice(cols[0], cols[-1] + 1) if cols.size else slice(0, 0),
        )

    @property
    def agent_slices(self) -> tuple[slice, slice]:
        """Rows and columns of the crop marked AGENT (the drone's footprint)."""
        return self._agent

    def crop(self, states: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
        """``(size, size)`` uint8 :class:`MapClass` crop of ``states`` (``(ny, nx)`` CellState
        codes on this mapper's grid) for a drone at ``(x, y)`` heading ``yaw`` (rad)."""
        spec = self.spec
        if states.shape != spec.shape:
            raise ValueError(f"states have shape {states.shape}, the grid is {spec.shape}")
        gx = (x - spec.origin[0]) / spec.resolution
        gy = (y - spec.origin[1]) / spec.resolution
        row0 = math.floor(gy) - self._radius
        col0 = math.floor(gx) - self._radius
        # yaw = quarter turns + a residual in [-pi/4, pi/4): positions are outer sums of a row
        # and a column vector, and a quarter turn of yaw only swaps and reverses the two, so it
        # turns the crop exactly.
        quarters = math.floor(yaw / (math.pi / 2) + 0.5)
        phi = yaw - quarters * (math.pi / 2)
        one = self._fixed_one
        out = np.empty((self.size, self.size), dtype=np.uint8)
        gather_crop(
            states,
            self._offsets,
            math.cos(phi),
            math.sin(phi),
            (gx - col0) * one,
            (gy - row0) * one,
            quarters % 4,
            self._bits,
            row0,
            col0,
            _STATE_TO_CLASS,
            out,
        )
        out[self._agent] = int(MapClass.AGENT)
        return out


def one_hot_map(crop: np.ndarray) -> np.ndarray:
    """``(4, H, W)`` float32 one-hot encoding of a :class:`MapClass` crop; channel = class."""
    classes = np.arange(NUM_MAP_CLASSES, dtype=crop.dtype).reshape(-1, 1, 1)
    return (crop[None] == classes).astype(np.float32)
