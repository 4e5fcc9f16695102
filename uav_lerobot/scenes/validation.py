"""Geometric and topological validation of floor plans (placeholder until the scenes work lands)."""

from uav_lerobot.scenes.schema import FloorPlan


def validate_floor_plan(plan: FloorPlan) -> None:
    """Raise :class:`~uav_lerobot.scenes.schema.FloorPlanError` if ``plan`` is not a valid scene."""
