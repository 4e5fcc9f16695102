"""Bad floor plans are rejected with messages naming the file, the element and the problem."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from uav_lerobot.scenes.schema import FloorPlanError, load_floor_plan, parse_floor_plan
from uav_lerobot.scenes.validation import MIN_PASSAGE, validate_floor_plan

Mutation = Callable[[dict], None]


def _set(key: str, value: object) -> Mutation:
    return lambda d: d.__setitem__(key, value)


def _room(i: int, **fields: object) -> Mutation:
    return lambda d: d["rooms"][i].update(fields)


def _door(**fields: object) -> Mutation:
    return lambda d: d["doors"][0].update(fields)


def _furniture(i: int, **fields: object) -> Mutation:
    return lambda d: d["furniture"][i].update(fields)


def _append(key: str, item: dict) -> Mutation:
    return lambda d: d.setdefault(key, []).append(item)


def _starts(*positions: list[float]) -> Mutation:
    return lambda d: d["evaluation_starts"].update(positions=[list(p) for p in positions])


def _test_split(n_positions: int) -> Mutation:
    def mutate(d: dict) -> None:
        d["split"] = "test"
        d["evaluation_starts"]["positions"] = [[2.5 + 0.01 * k, 2.5] for k in range(n_positions)]

    return mutate


# (case, mutation, element named in the message, problem named in the message)
BAD_PLANS: list[tuple[str, Mutation, str, str]] = [
    ("duplicate_id", _furniture(0, id="meeting"), "furniture 'meeting'", "duplicate id"),
    ("overlap", _room(1, rect=[4.5, 0, 9, 4]), "room 'meeting'", "overlaps room 'office'"),
    (
        "too_small",
        _append("rooms", {"id": "closet", "rect": [9, 0, 9.6, 4]}),
        "room 'closet'",
        "too small for the drone",
    ),
    (
        "door_unknown_room",
        _door(rooms=["office", "lobby"]),
        "door 'd_office_meeting'",
        "unknown room 'lobby'",
    ),
    (
        "door_same_room",
        _door(rooms=["office", "office"]),
        "door 'd_office_meeting'",
        "connects room 'office' to itself",
    ),
    ("door_off_wall", _door(center=[4, 2]), "door 'd_office_meeting'", "not on a wall shared"),
    ("door_in_corner", _door(center=[5, 0.5]), "door 'd_office_meeting'", "does not fit the wall"),
    ("door_narrow", _door(width=0.7), "door 'd_office_meeting'", "too narrow for the drone"),
    (
        "doors_overlap",
        _append(
            "doors", {"id": "d2", "rooms": ["meeting", "office"], "center": [5, 3.1], "width": 0.8}
        ),
        "door 'd2'",
        "overlaps door 'd_office_meeting'",
    ),
    ("unreachable", _set("doors", []), "room 'meeting'", "unreachable from 'office'"),
    (
        "furniture_class",
        _furniture(0, **{"class": "sofa"}),
        "furniture 'desk'",
        "unknown class 'sofa'",
    ),
    (
        "wall_class",
        _append("walls", {"id": "glass", "from": [1, 3], "to": [3, 3], "class": "glass"}),
        "wall 'glass'",
        "unknown class 'glass'",
    ),
    ("furniture_room", _furniture(0, room="attic"), "furniture 'desk'", "unknown room 'attic'"),
    (
        "furniture_outside",
        _furniture(0, rect=[-0.5, 0.4, 1.0, 1.2]),
        "furniture 'desk'",
        "not inside the interior of room 'office'",
    ),
    (
        "furniture_in_doorway",
        _furniture(0, rect=[4.3, 1.4, 4.9, 2.6]),
        "furniture 'desk'",
        "blocks doorway 'd_office_meeting'",
    ),
    (
        "wall_outside",
        _append("walls", {"id": "fence", "from": [8, 1], "to": [11, 1]}),
        "wall 'fence'",
        "outside the floor bounds",
    ),
    (
        "start_outside",
        _starts([2.5, 2.5], [20, 20]),
        "evaluation_starts.positions[1]",
        "outside every space",
    ),
    (
        "start_near_desk",
        _starts([1.2, 1.6]),
        "evaluation_starts.positions[0]",
        "from 'furniture_desk': too close",
    ),
    ("start_in_wall", _starts([5.0, 0.8]), "evaluation_starts.positions[0]", "too close"),
    ("start_in_doorway", _starts([5.0, 2.0]), "evaluation_starts.positions[0]", "jamb"),
    (
        "start_twice",
        _starts([2.5, 2.5], [2.5, 2.5]),
        "evaluation_starts.positions[1]",
        "listed twice",
    ),
    (
        "test_no_starts",
        lambda d: (d.pop("evaluation_starts"), d.update(split="test")),
        "evaluation_starts",
        "needs evaluation starts",
    ),
    ("test_two_starts", _test_split(2), "evaluation_starts", "exactly 15 positions x 4"),
    ("ceiling_below_door", _set("ceiling_height", 2.0), "ceiling_height", "lower than door_height"),
    (
        "ceiling_low",
        lambda d: d.update(ceiling_height=1.6, door_height=1.5),
        "ceiling_height",
        "too little headroom",
    ),
    # Parser-level problems.
    (
        "missing_field",
        lambda d: d["rooms"][0].pop("rect"),
        "room 'office'",
        "missing required field 'rect'",
    ),
    ("bad_rect", _room(0, rect=[0, 0, -1, 4]), "room 'office'", "x0 < x1"),
    ("unknown_key", _set("colour", "blue"), "colour", "unknown top-level field"),
    ("bad_width", _door(width="wide"), "door 'd_office_meeting'", "expected a number"),
]


def _write(tmp_path: Path, name: str, data: dict) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_tiny_is_valid(tiny_data: dict) -> None:
    validate_floor_plan(parse_floor_plan(tiny_data, "tiny.yaml"))


@pytest.mark.parametrize(
    ("case", "mutate", "element", "problem"), BAD_PLANS, ids=[c[0] for c in BAD_PLANS]
)
def test_bad_plan_is_rejected(
    tmp_path: Path, tiny_data: dict, case: str, mutate: Mutation, element: str, problem: str
) -> None:
    data = copy.deepcopy(tiny_data)
    mutate(data)
    path = _write(tmp_path, case, data)
    with pytest.raises(FloorPlanError) as info:
        load_floor_plan(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {element}: "), message
    assert problem in message, message
    assert info.value.source == str(path) and info.value.element == element


def test_in_memory_plans_name_their_source(tiny_data: dict) -> None:
    tiny_data["doors"][0]["width"] = 0.5
    plan = parse_floor_plan(tiny_data, "memory-plan")
    with pytest.raises(FloorPlanError, match=r"^memory-plan: door 'd_office_meeting': .*narrow"):
        validate_floor_plan(plan)


def test_narrowest_allowed_doorway_passes(tiny_data: dict) -> None:
    tiny_data["doors"][0]["width"] = MIN_PASSAGE
    validate_floor_plan(parse_floor_plan(tiny_data))
    assert pytest.approx(0.75) == MIN_PASSAGE


def test_invalid_yaml(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: broken\nrooms: [\n")
    with pytest.raises(FloorPlanError, match=r"broken\.yaml: file: is not valid YAML"):
        load_floor_plan(path)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.yaml"
    with pytest.raises(FloorPlanError, match=r"absent\.yaml: file: does not exist"):
        load_floor_plan(path)


def test_not_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(FloorPlanError, match=r"list\.yaml: floor plan: expected a mapping"):
        load_floor_plan(path)
