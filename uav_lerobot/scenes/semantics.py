"""Semantic classes of scene parts, as seen by the drone's camera.

The ids are the values stored in semantic images and lines; ``UNKNOWN`` means "no hit within the
sensor range". Policies see them one-hot (6 classes).
"""

from enum import IntEnum


class SemanticClass(IntEnum):
    """Class id of a surface hit by a camera ray."""

    WALL = 0
    DOOR = 1
    FLOOR = 2
    CEILING = 3
    UNLABELED = 4  # furniture and other clutter
    UNKNOWN = 5  # no hit within the sensor range

    @classmethod
    def from_name(cls, name: str) -> "SemanticClass":
        """Parse a lower-case class name (``"wall"``, ``"door"``...); ``KeyError`` if unknown."""
        return cls[name.upper()]


NUM_SEMANTIC_CLASSES = len(SemanticClass)
SEMANTIC_NAMES: tuple[str, ...] = tuple(c.name.lower() for c in SemanticClass)
#: Classes a scene part may be labelled with in a floor-plan file (``unknown`` is sensor-only).
LABELLABLE_CLASSES: tuple[str, ...] = tuple(n for n in SEMANTIC_NAMES if n != "unknown")
#: RGB colours for false-colour displays, one per class id.
SEMANTIC_COLORS: tuple[tuple[int, int, int], ...] = (
    (170, 170, 170),  # wall: grey
    (230, 120, 30),  # door: orange
    (90, 160, 90),  # floor: green
    (120, 150, 220),  # ceiling: light blue
    (200, 60, 160),  # unlabeled / furniture: magenta
    (0, 0, 0),  # unknown: black
)
