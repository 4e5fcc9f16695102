"""Which cells of a floor plan's grid are obstacles at flight height, and which count for coverage.

A cell is *open* when its centre lies on the floor of a space (room, corridor, open space) and
outside every box that overlaps the drone's flight slab (walls, door jambs, partition walls,
furniture taller than the slab's bottom). Floor under low furniture (a 0.75 m desk) is open: the
drone flies over it. The *explorable* cells are the 4-connected region of open cells with the
most cells where the drone fits (clearance at least its circumradius): the floor the drone can
reach and see from where it spawns, since the rooms of a valid plan connect through doorways.
Sealed pockets (behind a shelf, closed off by partitions) are excluded: no ray can observe them.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from uav_lerobot.mapping.distance import distance_to_closed
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.geometry import Box, scene_boxes
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.sim.spec import DEFAULT_DRONE

_EPS = 1e-9


def _box_cells(mask: np.ndarray, spec: GridSpec, box: Box) -> None:
    """Set ``mask`` where the cell centre lies inside the (possibly rotated) box footprint."""
    corners = np.array(box.footprint())
    (iy0, ix0), (iy1, ix1) = (
        spec.world_to_cell(*corners.min(axis=0)),
        spec.world_to_cell(*corners.max(axis=0)),
    )
    iy0, ix0 = max(int(iy0), 0), max(int(ix0), 0)
    iy1, ix1 = min(int(iy1) + 1, spec.ny), min(int(ix1) + 1, spec.nx)
    if iy0 >= iy1 or ix0 >= ix1:
        return
    xs, _ = spec.cell_to_world(0, np.arange(ix0, ix1))
    _, ys = spec.cell_to_world(np.arange(iy0, iy1), 0)
    dx = xs[None, :] - box.center[0]
    dy = ys[:, None] - box.center[1]
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    inside = (np.abs(c * dx + s * dy) <= box.half[0] + _EPS) & (
        np.abs(c * dy - s * dx) <= box.half[1] + _EPS
    )
    mask[iy0:iy1, ix0:ix1] |= inside


def obstacle_mask(
    plan: FloorPlan,
    spec: GridSpec,
    flight_height: float = DEFAULT_DRONE.flight_height,
    half_height: float = DEFAULT_DRONE.half_size[2],
) -> np.ndarray:
    """``(ny, nx)`` bool: cells whose centre lies inside a box overlapping the flight slab
    ``[flight_height - half_height, flight_height + half_height]``."""
    mask = np.zeros(spec.shape, dtype=bool)
    for box in scene_boxes(plan):
        if box.spans_height(flight_height - half_height, flight_height + half_height):
            _box_cells(mask, spec, box)
    return mask


def floor_mask(plan: FloorPlan, spec: GridSpec) -> np.ndarray:
    """``(ny, nx)`` bool: cells whose centre lies inside a space's rectangle (edges included)."""
    xs, _ = spec.cell_to_world(0, np.arange(spec.nx))
    _, ys = spec.cell_to_world(np.arange(spec.ny), 0)
    mask = np.zeros(spec.shape, dtype=bool)
    for space in plan.rooms:
        r = space.rect
        cols = (xs >= r.x0 - _EPS) & (xs <= r.x1 + _EPS)
        rows = (ys >= r.y0 - _EPS) & (ys <= r.y1 + _EPS)
        mask |= rows[:, None] & cols[None, :]
    return mask


@lru_cache(maxsize=32)
def _explorable(plan: FloorPlan, spec: GridSpec, flight_height: float) -> np.ndarray:
    open_cells = floor_mask(plan, spec) & ~obstacle_mask(plan, spec, flight_height)
    cells = open_cells.astype(np.uint8)
    # Distance (cells, centre to centre) to the nearest closed cell; the obstacle surface can be
    # up to half a cell nearer.
    dist = distance_to_closed(cells)
    fits = (dist - 0.5) * spec.resolution >= DEFAULT_DRONE.circumradius
    n_labels, labels = cv2.connectedComponents(cells, connectivity=4)
    fitting = np.bincount(labels[fits], minlength=n_labels)
    fitting[0] = 0  # label 0: closed cells
    if fitting.max() == 0:
        raise ValueError(f"floor plan '{plan.name}': the drone fits nowhere at this resolution")
    mask = labels == int(np.argmax(fitting))
    mask.flags.writeable = False
    return mask


def explorable_mask(
    plan: FloorPlan, spec: GridSpec, flight_height: float = DEFAULT_DRONE.flight_height
) -> np.ndarray:
    """``(ny, nx)`` read-only bool mask of the cells that count for coverage (module docstring).

    Cached per ``(plan, spec, flight_height)``; the same array object is returned each time.
    """
    return _explorable(plan, spec, float(flight_height))
