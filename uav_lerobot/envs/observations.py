"""Observation keys, the thesis's observation sets O1..O6 (and O7, O8), and their gymnasium spaces.

Keys are the dataset feature keys without the ``observation.`` prefix. Class maps (occupancy,
semantic image and line) are integer class ids; policies one-hot them in their processors.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from uav_lerobot.mapping.cells import NUM_MAP_CLASSES
from uav_lerobot.scenes.semantics import NUM_SEMANTIC_CLASSES
from uav_lerobot.sim.spec import DEFAULT_CAMERA, CameraSpec

OCCUPANCY = "occupancy"
DEPTH_LINE = "depth_line"
SEMANTIC_LINE = "semantic_line"
DEPTH = "depth"
SEMANTIC = "semantic"
LINEAR_VELOCITY = "linear_velocity"
ANGULAR_VELOCITY = "angular_velocity"
FRONTIER_GUIDE = "frontier_guide"

ALL_KEYS: tuple[str, ...] = (
    OCCUPANCY,
    DEPTH_LINE,
    SEMANTIC_LINE,
    DEPTH,
    SEMANTIC,
    LINEAR_VELOCITY,
    ANGULAR_VELOCITY,
    FRONTIER_GUIDE,
)
#: Keys that need the full 48x64 ray-cast image (the others need only the centre line).
IMAGE_KEYS = frozenset({DEPTH, SEMANTIC})
_VELOCITIES = (LINEAR_VELOCITY, ANGULAR_VELOCITY)

#: The thesis's observation sets (section 4 / Tables 7.1-7.3), and two that are not the thesis's:
#: O7, O4 with the frontier guide (:mod:`uav_lerobot.mapping.frontier_guide`), and O8, O6 with
#: it (the velocities are the last action under the ideal controller: a memoryless policy that
#: sees them can commit to a turn instead of alternating).
OBSERVATION_SETS: dict[str, tuple[str, ...]] = {
    "O1": (OCCUPANCY, DEPTH_LINE),
    "O2": (OCCUPANCY, DEPTH_LINE, *_VELOCITIES),
    "O3": (OCCUPANCY, DEPTH_LINE, SEMANTIC),
    "O4": (OCCUPANCY, DEPTH_LINE, SEMANTIC_LINE),
    "O5": (OCCUPANCY, DEPTH_LINE, SEMANTIC, *_VELOCITIES),
    "O6": (OCCUPANCY, DEPTH_LINE, SEMANTIC_LINE, *_VELOCITIES),
    "O7": (OCCUPANCY, DEPTH_LINE, SEMANTIC_LINE, FRONTIER_GUIDE),
    "O8": (OCCUPANCY, DEPTH_LINE, SEMANTIC_LINE, *_VELOCITIES, FRONTIER_GUIDE),
}

#: Velocity bound used for the observation space (m/s and rad/s); far above any commanded speed.
VELOCITY_BOUND = 10.0
#: Egocentric map side (cells) and cell size (m): 64 x 0.15 m = 9.6 m across, > 2 x the 4 m
#: sensor range.
MAP_SIZE = 64
MAP_CELL = 0.15


def resolve_observation_keys(observations: str | Sequence[str]) -> tuple[str, ...]:
    """Turn ``"O1".."O8"``, ``"all"`` or an explicit list of keys into an ordered key tuple."""
    if isinstance(observations, str):
        if observations == "all":
            return ALL_KEYS
        if observations in OBSERVATION_SETS:
            return OBSERVATION_SETS[observations]
        raise ValueError(
            f"unknown observation set {observations!r}: use one of "
            f"{', '.join(OBSERVATION_SETS)}, 'all', or a list of keys from {', '.join(ALL_KEYS)}"
        )
    keys = tuple(observations)
    unknown = [k for k in keys if k not in ALL_KEYS]
    if unknown or not keys:
        raise ValueError(
            f"unknown observation keys {unknown} (valid: {', '.join(ALL_KEYS)})"
            if unknown
            else "observation key list is empty"
        )
    if len(set(keys)) != len(keys):
        raise ValueError(f"duplicate observation keys in {list(keys)}")
    return keys


#: Class ids of the class-map keys (the others are measurements).
NUM_CLASSES: dict[str, int] = {
    OCCUPANCY: NUM_MAP_CLASSES,
    SEMANTIC_LINE: NUM_SEMANTIC_CLASSES,
    SEMANTIC: NUM_SEMANTIC_CLASSES,
}


def observation_space(
    keys: Sequence[str], camera: CameraSpec = DEFAULT_CAMERA, map_size: int = MAP_SIZE
) -> spaces.Dict:
    """The Dict observation space for ``keys``: every key's shape, type and bounds, defined
    here only (policies read their input shapes from it)."""
    h, w, r = camera.height, camera.width, camera.max_range
    table = {
        OCCUPANCY: spaces.Box(0, NUM_CLASSES[OCCUPANCY] - 1, (map_size, map_size), np.uint8),
        DEPTH_LINE: spaces.Box(0.0, r, (w,), np.float32),
        SEMANTIC_LINE: spaces.Box(0, NUM_CLASSES[SEMANTIC_LINE] - 1, (w,), np.uint8),
        DEPTH: spaces.Box(0.0, r, (h, w), np.float32),
        SEMANTIC: spaces.Box(0, NUM_CLASSES[SEMANTIC] - 1, (h, w), np.uint8),
        LINEAR_VELOCITY: spaces.Box(-VELOCITY_BOUND, VELOCITY_BOUND, (3,), np.float32),
        ANGULAR_VELOCITY: spaces.Box(-VELOCITY_BOUND, VELOCITY_BOUND, (3,), np.float32),
        FRONTIER_GUIDE: spaces.Box(-1.0, 1.0, (3,), np.float32),
    }
    return spaces.Dict({k: table[k] for k in keys})
