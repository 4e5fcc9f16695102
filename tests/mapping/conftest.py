"""Fixtures for the mapping tests, and an exact 2-D ray caster against a plan's boxes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import uav_lerobot.scenes
from uav_lerobot.mapping import GridSpec, explorable_mask
from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.schema import FloorPlan, load_floor_plan

TINY = Path(uav_lerobot.scenes.__file__).parent / "data/tiny.yaml"


class PlanRaycaster:
    """Casts rays in the horizontal plane against the boxes that span the flight slab (slab
    method in each box's frame): the reference sensor for the grid tests."""

    def __init__(self, plan: FloorPlan, flight_height: float = 1.2, half_height: float = 0.05):
        boxes = [
            b
            for b in scene_boxes(plan)
            if b.spans_height(flight_height - half_height, flight_height + half_height)
        ]
        self.centers = np.array([b.center[:2] for b in boxes])
        self.halves = np.array([b.half[:2] for b in boxes])
        self.cos = np.array([math.cos(b.yaw) for b in boxes])
        self.sin = np.array([math.sin(b.yaw) for b in boxes])

    def cast(
        self, x: float, y: float, angles: np.ndarray, max_range: float = 4.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Ranges (clipped at ``max_range``) and hit flags of rays from ``(x, y)``."""
        angles = np.asarray(angles, dtype=np.float64)[:, None]
        dx, dy = np.cos(angles), np.sin(angles)
        ox, oy = x - self.centers[:, 0], y - self.centers[:, 1]
        # Ray in each box's frame.
        lox, loy = self.cos * ox + self.sin * oy, -self.sin * ox + self.cos * oy
        ldx, ldy = self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy
        with np.errstate(divide="ignore", invalid="ignore"):
            tx1, tx2 = (-self.halves[:, 0] - lox) / ldx, (self.halves[:, 0] - lox) / ldx
            ty1, ty2 = (-self.halves[:, 1] - loy) / ldy, (self.halves[:, 1] - loy) / ldy
        inside_x = np.abs(lox) <= self.halves[:, 0]
        inside_y = np.abs(loy) <= self.halves[:, 1]
        # A ray parallel to a slab is inside it for all t or never.
        tx_lo = np.where(ldx == 0, np.where(inside_x, -np.inf, np.inf), np.minimum(tx1, tx2))
        tx_hi = np.where(ldx == 0, np.where(inside_x, np.inf, -np.inf), np.maximum(tx1, tx2))
        ty_lo = np.where(ldy == 0, np.where(inside_y, -np.inf, np.inf), np.minimum(ty1, ty2))
        ty_hi = np.where(ldy == 0, np.where(inside_y, np.inf, -np.inf), np.maximum(ty1, ty2))
        t_in = np.maximum(tx_lo, ty_lo)
        t_out = np.minimum(tx_hi, ty_hi)
        hit = (t_out >= np.maximum(t_in, 0.0)) & (t_in <= t_out)
        t = np.where(hit, np.maximum(t_in, 0.0), np.inf).min(axis=1)
        return np.minimum(t, max_range), t < max_range


@pytest.fixture(scope="session")
def tiny_plan() -> FloorPlan:
    """The two-room test floor."""
    return load_floor_plan(TINY)


@pytest.fixture(scope="session")
def tiny_spec(tiny_plan: FloorPlan) -> GridSpec:
    """Its 0.1 m grid."""
    return GridSpec.for_plan(tiny_plan)


@pytest.fixture(scope="session")
def tiny_explorable(tiny_plan: FloorPlan, tiny_spec: GridSpec) -> np.ndarray:
    """Its explorable mask."""
    return explorable_mask(tiny_plan, tiny_spec)


@pytest.fixture(scope="session")
def tiny_caster(tiny_plan: FloorPlan) -> PlanRaycaster:
    """A ray caster on it."""
    return PlanRaycaster(tiny_plan)
