"""Cell codes of the world occupancy grid, classes of the egocentric map and its cell centres."""

from enum import IntEnum

import numpy as np


class CellState(IntEnum):
    """State of a world-grid cell, as stored in :class:`~uav_lerobot.mapping.grid.OccupancyGrid`."""

    UNKNOWN = 0
    FREE = 1
    OCCUPIED = 2


class MapClass(IntEnum):
    """Class of an egocentric-map cell; policies see it one-hot in this order."""

    AGENT = 0
    OCCUPIED = 1
    FREE = 2
    UNKNOWN = 3


NUM_MAP_CLASSES = len(MapClass)
MAP_CLASS_NAMES: tuple[str, ...] = tuple(c.name.lower() for c in MapClass)
#: RGB colours for displays, one per map class.
MAP_CLASS_COLORS: tuple[tuple[int, int, int], ...] = (
    (220, 40, 40),  # agent: red
    (30, 30, 30),  # occupied: near-black
    (235, 235, 235),  # free: near-white
    (128, 128, 128),  # unknown: grey
)


def crop_cell_centres(size: int, cell: float) -> np.ndarray:
    """``(size,)`` offsets (m) from the drone of an egocentric crop's cell centres: row ``i``'s
    centre lies ``(size/2 - i - 0.5) * cell`` ahead, column ``i``'s as far to the left."""
    return (size / 2 - 0.5 - np.arange(size)) * cell
