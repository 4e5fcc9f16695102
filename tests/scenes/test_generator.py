"""Procedural floors: always valid, in the training ranges, deterministic per seed."""

from __future__ import annotations

import hashlib
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.scenes.generator import generate_floor_plan
from uav_lerobot.scenes.schema import parse_floor_plan
from uav_lerobot.scenes.spawns import spawn_clearance_ok
from uav_lerobot.scenes.validation import validate_floor_plan

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_generated_plans_are_valid_and_in_range(seed: int, check_training_ranges) -> None:
    plan = generate_floor_plan(seed)
    assert plan.name == f"gen:{seed}" and plan.split == "generated"
    validate_floor_plan(plan)
    validate_floor_plan(parse_floor_plan(plan.to_dict(), "round-trip"))  # file format too
    check_training_ranges(plan)
    assert any(s.kind == "corridor" for s in plan.rooms)
    assert sum(s.kind == "room" for s in plan.rooms) >= 2
    assert plan.furniture
    starts = plan.evaluation_starts
    assert starts is not None and len(starts.poses()) == 60
    assert all(spawn_clearance_ok(plan, x, y) for x, y in starts.positions)


@settings(max_examples=30, deadline=None)
@given(SEEDS, SEEDS)
def test_deterministic_and_seeds_differ(a: int, b: int) -> None:
    assert generate_floor_plan(a) == generate_floor_plan(a)
    assert generate_floor_plan(a).to_dict() == generate_floor_plan(a).to_dict()
    if a != b:
        assert generate_floor_plan(a).to_dict() != generate_floor_plan(b).to_dict()


def test_some_seeds_have_a_second_corridor() -> None:
    counts = {sum(s.kind == "corridor" for s in generate_floor_plan(k).rooms) for k in range(20)}
    assert counts == {1, 2}


@pytest.mark.parametrize("bad", [-1, 1.5, "3", True])
def test_bad_seed(bad: object) -> None:
    with pytest.raises(ValueError, match="non-negative integer"):
        generate_floor_plan(bad)  # type: ignore[arg-type]


#: sha256 of the plans of these seeds (``to_dict`` as sorted JSON, in this order): the held-out
#: and validation floors behind committed results must never change.
FINGERPRINT_SEEDS = (0, 1, 2, 3, 4, 101, *range(201, 213), *range(301, 325))
FINGERPRINT = "3031dc8a3bfd42ffead332235dfeb677cc425ee9e313ebb74564541295e32c48"


def test_generated_floors_are_unchanged() -> None:
    digest = hashlib.sha256()
    for seed in FINGERPRINT_SEEDS:
        digest.update(json.dumps(generate_floor_plan(seed).to_dict(), sort_keys=True).encode())
    assert digest.hexdigest() == FINGERPRINT
