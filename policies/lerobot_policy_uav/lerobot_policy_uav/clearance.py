"""Sector clearance: how far the nearest mapped obstacle lies in each direction around the drone.

A policy input derived from the egocentric occupancy map (``--policy.clearance_sectors=S``), not
an env observation, so every dataset and env that has the map feeds it. The circle of
:data:`CLEARANCE_RADIUS_M` around the drone's centre is cut into ``S`` equal sectors, sector
``k`` centred on the bearing ``2 pi k / S`` counter-clockwise from straight ahead (the map is
heading-aligned, so the sectors turn with the drone). Sector ``k``'s value is the distance from
the drone's centre to the centre of the nearest OCCUPIED map cell in it, divided by the radius:
0 touches the centre, 1 means no mapped obstacle within the radius. Unknown cells count as free
(the map input shows them).

Why: the drone's square footprint reaches 0.39 m from its centre at the corners, 0.11 m beyond
its half-width, so whether a turn in place clears a wall is decided within a cell or two of the
map, finer than the 2x2-pooled map the CNN reads and outside the camera's 105-degree view.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
from torch import Tensor

from uav_lerobot.envs.observations import MAP_CELL, MAP_SIZE
from uav_lerobot.mapping.cells import MapClass, crop_cell_centres

#: The canonical-input key of the clearance vector (a derived input, not a dataset feature).
CLEARANCE_KEY = "observation.occupancy_clearance"
#: How far around the drone the clearance looks (m); farther obstacles read as 1.
CLEARANCE_RADIUS_M = 1.5


def check_clearance_sectors(sectors: int) -> None:
    """Raise ``ValueError`` unless ``sectors`` is 0 (no clearance input) or at least 4."""
    if isinstance(sectors, bool) or not isinstance(sectors, int) or sectors < 0 or 0 < sectors < 4:
        raise ValueError(f"clearance_sectors must be 0 (off) or an integer >= 4, got {sectors!r}")


@functools.lru_cache(maxsize=8)
def clearance_table(
    sectors: int, map_size: int = MAP_SIZE, cell: float = MAP_CELL, device: str = "cpu"
) -> tuple[Tensor, Tensor]:
    """``(cells, distances)``, both ``(sectors, K)``: the flat indices into a ``map_size`` x
    ``map_size`` map of the cells whose centres lie in each sector within the radius, and their
    distances / radius. Sectors with fewer than ``K`` cells are padded with distance 1 (clear:
    never below the true minimum)."""
    check_clearance_sectors(sectors)
    # In numpy, so that tracing (the ONNX export) sees the tables as constants.
    offsets = crop_cell_centres(map_size, cell)
    forward, left = np.meshgrid(offsets, offsets, indexing="ij")  # by row, by column
    distance = (np.hypot(forward, left) / CLEARANCE_RADIUS_M).ravel()
    bearing = np.arctan2(left, forward).ravel()
    sector = np.round(bearing / (2 * math.pi / sectors)).astype(np.int64) % sectors
    members = [np.flatnonzero((sector == k) & (distance <= 1.0)) for k in range(sectors)]
    width = max(len(m) for m in members)
    cells = np.zeros((sectors, width), dtype=np.int64)
    distances = np.ones((sectors, width), dtype=np.float32)
    for k, m in enumerate(members):
        cells[k, : len(m)] = m
        distances[k, : len(m)] = distance[m]
    return torch.from_numpy(cells).to(device), torch.from_numpy(distances).to(device)


def occupancy_clearance(ids: Tensor, sectors: int) -> Tensor:
    """``(B, H, W)`` egocentric map class ids -> ``(B, sectors)`` float32 clearance in [0, 1]
    (module docstring): each sector's cells gathered, the occupied ones' least distance.
    Written with indexing, ``where`` and ``amin`` only, so it exports to ONNX."""
    cells, distances = clearance_table(sectors, ids.shape[-1], MAP_CELL, str(ids.device))
    occupied = ids.reshape(ids.shape[0], -1)[:, cells] == int(MapClass.OCCUPIED)
    clear = torch.ones((), dtype=distances.dtype, device=distances.device)
    return torch.where(occupied, distances, clear).amin(dim=-1)
