"""Average visitation maps: per cell, the fraction of episodes whose drone swept it and the
fraction of episodes whose final map observed it (the thesis's Figs. 7.3-7.5)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec

_SHIFT = 4  # sub-pixel bits for cv2 drawing


@dataclass(frozen=True)
class PackedMask:
    """A boolean ``(ny, nx)`` mask stored as bits (cheap to send between processes)."""

    shape: tuple[int, int]
    bits: np.ndarray

    @classmethod
    def pack(cls, mask: np.ndarray) -> PackedMask:
        """Pack a boolean 2-D mask."""
        mask = np.asarray(mask, dtype=bool)
        return cls((int(mask.shape[0]), int(mask.shape[1])), np.packbits(mask, axis=None))

    def unpack(self) -> np.ndarray:
        """The boolean mask."""
        n = self.shape[0] * self.shape[1]
        return np.unpackbits(self.bits, count=n).astype(bool).reshape(self.shape)


def swept_mask(
    spec: GridSpec, trajectory: Sequence[tuple[float, float]], radius_m: float
) -> np.ndarray:
    """Cells ``[iy, ix]`` within ``radius_m`` of the polyline through the trajectory's positions."""
    mask = np.zeros(spec.shape, np.uint8)
    xy = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    if xy.size == 0:
        return mask.astype(bool)
    cols = (xy[:, 0] - spec.origin[0]) / spec.resolution - 0.5
    rows = (xy[:, 1] - spec.origin[1]) / spec.resolution - 0.5
    pts = np.round(np.stack([cols, rows], axis=1) * (1 << _SHIFT)).astype(np.int32)
    thickness = max(1, round(2 * radius_m / spec.resolution))
    cv2.polylines(mask, [pts], False, 1, thickness, cv2.LINE_8, _SHIFT)
    cv2.circle(
        mask, tuple(int(v) for v in pts[0]), (thickness << _SHIFT) // 2, 1, -1, cv2.LINE_8, _SHIFT
    )
    return mask.astype(bool)


def observed_mask(states: np.ndarray) -> np.ndarray:
    """Cells of a grid state array that are no longer UNKNOWN."""
    return np.asarray(states) != int(CellState.UNKNOWN)


@dataclass
class VisitationMap:
    """Per-cell counts over the episodes of one policy on one scene."""

    spec: GridSpec
    n_episodes: int = 0
    visited: np.ndarray = field(init=False)
    observed: np.ndarray = field(init=False)
    starts: list[tuple[float, float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.visited = np.zeros(self.spec.shape, np.int32)
        self.observed = np.zeros(self.spec.shape, np.int32)

    def add(
        self, visited: np.ndarray, observed: np.ndarray, start: tuple[float, float, float]
    ) -> None:
        """Count one episode's swept and observed masks and remember its start pose."""
        if visited.shape != self.spec.shape or observed.shape != self.spec.shape:
            raise ValueError(f"masks {visited.shape}/{observed.shape} != grid {self.spec.shape}")
        self.visited += visited
        self.observed += observed
        self.starts.append(start)
        self.n_episodes += 1

    def fractions(self) -> tuple[np.ndarray, np.ndarray]:
        """Fraction of episodes that swept / observed each cell, float ``(ny, nx)`` in [0, 1]."""
        n = max(self.n_episodes, 1)
        return self.visited / n, self.observed / n
