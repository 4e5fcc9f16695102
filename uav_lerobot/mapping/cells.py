"""Cell codes of the world occupancy grid and classes of the egocentric map."""

from enum import IntEnum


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
