"""Shared fixtures for the scene tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from uav_lerobot.scenes.schema import FloorPlan

DATA = Path(__file__).resolve().parents[2] / "uav_lerobot" / "scenes" / "data"


@pytest.fixture
def tiny_data() -> dict:
    """The tiny dev scene as plain YAML data, ready to be mutated."""
    return yaml.safe_load((DATA / "tiny.yaml").read_text())


def _check_training_ranges(plan: FloorPlan) -> None:
    """Assert the thesis's training-floor ranges: rooms 3x6 to 9x9 m, corridors 2-3 m wide
    and 3-15 m long, doorways 1-2 m."""
    for s in plan.rooms:
        short, long = sorted((s.rect.width, s.rect.height))
        if s.kind == "corridor":
            assert 2 - 1e-9 <= short <= 3 + 1e-9, (plan.name, s.id, short)
            assert 3 - 1e-9 <= long <= 15 + 1e-9, (plan.name, s.id, long)
        else:
            assert short >= 3 - 1e-9 and long <= 9 + 1e-9, (plan.name, s.id, short, long)
            assert short * long >= 18 - 1e-6, (plan.name, s.id, short * long)
    for d in plan.doors:
        assert 1 - 1e-9 <= d.width <= 2 + 1e-9, (plan.name, d.id, d.width)


@pytest.fixture(scope="session")
def check_training_ranges() -> Callable[[FloorPlan], None]:
    """A function asserting that a plan fits the training ranges."""
    return _check_training_ranges
