"""Frontiers of the world grid: FREE cells next to UNKNOWN ones, grouped into clusters.

Used by the frontier-exploration expert to pick where to fly next, and by the frontier guide
observation (:mod:`uav_lerobot.mapping.frontier_guide`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
_RECT = np.ones((3, 3), dtype=np.uint8)
_UNKNOWN, _FREE = int(CellState.UNKNOWN), int(CellState.FREE)


@dataclass(frozen=True, eq=False)
class FrontierCluster:
    """An 8-connected group of frontier cells."""

    cells: np.ndarray  # (n, 2) intp rows of (iy, ix)
    centroid: tuple[float, float]  # world (x, y) of the mean cell centre (m)

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(self.cells.shape[0])


def planning_states(states: np.ndarray) -> np.ndarray:
    """A copy of ``states`` where UNKNOWN pin-holes inside free space read FREE.

    A hole is an UNKNOWN cell that the morphological closing (3x3) of the FREE cells covers: the
    gaps far rays leave between them, never the inside of a wall (its faces are OCCUPIED).
    """
    free = (states == _FREE).view(np.uint8)
    closed = cv2.erode(
        cv2.dilate(free, _RECT), _RECT, borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    out = states.copy()
    out[(closed.view(bool)) & (states == _UNKNOWN)] = _FREE
    return out


def frontier_mask(states: np.ndarray) -> np.ndarray:
    """``(ny, nx)`` bool: FREE cells with an UNKNOWN 4-neighbour (beyond the border is not
    UNKNOWN)."""
    unknown = (states == int(CellState.UNKNOWN)).view(np.uint8)
    near = cv2.dilate(unknown, _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return near.view(bool) & (states == int(CellState.FREE))


def frontier_clusters(mask: np.ndarray, spec: GridSpec, min_size: int = 5) -> list[FrontierCluster]:
    """8-connected components of ``mask`` (``(ny, nx)`` bool on ``spec``'s grid) with at least
    ``min_size`` cells, largest first (ties: the one whose first cell comes first row-major)."""
    mask = np.ascontiguousarray(mask, dtype=bool)
    n_labels, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    flat = np.flatnonzero(mask)
    lab = labels.ravel().take(flat)
    areas = np.bincount(lab, minlength=n_labels)
    wanted = areas >= min_size
    wanted[0] = False  # label 0: background
    ids = np.flatnonzero(wanted)
    if ids.size == 0:
        return []
    keep = wanted[lab]
    flat, lab = flat[keep], lab[keep]
    order = np.argsort(lab.astype(np.uint16) if n_labels <= 1 << 16 else lab, kind="stable")
    flat, lab = flat[order], lab[order]
    iy, ix = np.divmod(flat, mask.shape[1])
    sizes = areas[ids]
    mean_iy = np.bincount(lab, weights=iy, minlength=n_labels)[ids] / sizes
    mean_ix = np.bincount(lab, weights=ix, minlength=n_labels)[ids] / sizes
    wx, wy = spec.cell_to_world(mean_iy, mean_ix)
    groups = np.split(np.stack((iy, ix), axis=1), np.cumsum(sizes)[:-1])
    return [
        FrontierCluster(groups[i], (float(wx[i]), float(wy[i])))
        for i in np.argsort(-sizes, kind="stable")
    ]
