"""Top-down RGB view of an episode: occupancy grid, trajectory and drone (``env.render()``)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.spec import DroneSpec

_STATE_COLORS = np.zeros((256, 3), np.uint8)
_STATE_COLORS[CellState.UNKNOWN] = (128, 128, 128)
_STATE_COLORS[CellState.FREE] = (240, 240, 240)
_STATE_COLORS[CellState.OCCUPIED] = (30, 30, 30)
_TRAJECTORY_COLOR = (40, 110, 230)
_DRONE_COLOR = (220, 40, 40)


class TopDownRenderer:
    """Draws a grid of fixed spec at ``px_per_cell`` pixels per cell, world +y up."""

    def __init__(self, spec: GridSpec, px_per_cell: int = 2) -> None:
        self.spec = spec
        self.px_per_cell = px_per_cell

    def _to_px(self, x: float, y: float) -> tuple[int, int]:
        s = self.spec
        ny = s.shape[0]
        col = (x - s.origin[0]) / s.resolution * self.px_per_cell
        row = (ny - (y - s.origin[1]) / s.resolution) * self.px_per_cell
        return int(round(col)), int(round(row))

    def render(
        self,
        states: np.ndarray,
        trajectory: list[tuple[float, float]],
        pose: tuple[float, float, float],
        drone: DroneSpec,
    ) -> np.ndarray:
        """The RGB frame (H, W, 3) uint8."""
        img = _STATE_COLORS[states[::-1]]
        k = self.px_per_cell
        img = np.ascontiguousarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))
        if len(trajectory) > 1:
            pts = np.array([self._to_px(x, y) for x, y in trajectory], np.int32)
            cv2.polylines(img, [pts], False, _TRAJECTORY_COLOR, 1, cv2.LINE_AA)
        x, y, yaw = pose
        r = drone.circumradius
        tip = (x + r * math.cos(yaw), y + r * math.sin(yaw))
        left = (x + r * math.cos(yaw + 2.5), y + r * math.sin(yaw + 2.5))
        right = (x + r * math.cos(yaw - 2.5), y + r * math.sin(yaw - 2.5))
        tri = np.array([self._to_px(*p) for p in (tip, left, right)], np.int32)
        cv2.fillPoly(img, [tri], _DRONE_COLOR, cv2.LINE_AA)
        return img
