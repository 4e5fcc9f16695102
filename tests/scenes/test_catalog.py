"""The shipped catalog: every scene loads, validates and fits the thesis's ranges."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.scenes.catalog import (
    DEV_SCENES,
    SCENE_NAMES,
    TEST_SCENES,
    TRAIN_SCENES,
    list_scenes,
    load_scene,
)
from uav_lerobot.scenes.schema import FloorPlanError, load_floor_plan
from uav_lerobot.scenes.spawns import spawn_clearance_mask, spawn_clearance_ok, spawn_spaces
from uav_lerobot.scenes.validation import validate_floor_plan

DATA = Path(__file__).resolve().parents[2] / "uav_lerobot" / "scenes" / "data"


def test_names() -> None:
    assert SCENE_NAMES == ("train_1", "train_2", "train_3", "test_A", "test_B", "test_C")
    assert TRAIN_SCENES + TEST_SCENES == SCENE_NAMES
    assert {p.stem for p in DATA.glob("*.yaml")} == set(SCENE_NAMES + DEV_SCENES)


@pytest.mark.parametrize("name", SCENE_NAMES + DEV_SCENES)
def test_scene_loads_and_validates(name: str) -> None:
    plan = load_scene(name)
    assert plan.name == name
    assert load_scene(name) is plan  # cached
    validate_floor_plan(plan)
    assert plan == load_floor_plan(DATA / f"{name}.yaml")


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_every_room_has_spawn_area(name: str) -> None:
    plan = load_scene(name)
    for room in spawn_spaces(plan):
        r = room.rect
        gx, gy = np.meshgrid(np.arange(r.x0, r.x1, 0.1), np.arange(r.y0, r.y1, 0.1))
        valid = spawn_clearance_mask(plan, np.stack([gx.ravel(), gy.ravel()], axis=1))
        assert valid.sum() * 0.01 >= 1.0, (name, room.id)  # at least 1 m2


@pytest.mark.parametrize("name", TRAIN_SCENES)
def test_training_scenes_fit_the_ranges(name: str, check_training_ranges) -> None:
    plan = load_scene(name)
    assert plan.split == "train"
    check_training_ranges(plan)
    assert 5 <= len(plan.rooms) <= 9
    assert any(s.kind == "corridor" for s in plan.rooms)
    assert 100 <= sum(s.rect.width * s.rect.height for s in plan.rooms) <= 250
    assert any(f.height >= 1.8 for f in plan.furniture)  # blocks at flight height
    assert any(f.height == 0.75 for f in plan.furniture)  # desks


def test_training_layouts_differ() -> None:
    layouts = {tuple(s.rect for s in load_scene(n).rooms) for n in TRAIN_SCENES}
    assert len(layouts) == len(TRAIN_SCENES)


@pytest.mark.parametrize("name", TEST_SCENES)
def test_test_scenes(name: str) -> None:
    plan = load_scene(name)
    assert plan.split == "test"
    assert {d.width for d in plan.doors} == {0.9}
    starts = plan.evaluation_starts
    assert starts is not None and len(starts.positions) == 15
    assert starts.yaws_deg == (0, 90, 180, 270) and len(starts.poses()) == 60
    for x, y in starts.positions:
        assert spawn_clearance_ok(plan, x, y)
        space = next(s for s in plan.rooms if s.rect.contains(x, y))
        assert space.kind != "corridor", (name, x, y)
    train_layouts = {tuple(s.rect for s in load_scene(n).rooms) for n in TRAIN_SCENES}
    assert tuple(s.rect for s in plan.rooms) not in train_layouts


def test_test_c_has_a_large_open_space() -> None:
    plan = load_scene("test_C")
    assert max(s.rect.width * s.rect.height for s in plan.rooms if s.kind == "open") >= 80


def test_generated_and_path_scenes(tmp_path: Path) -> None:
    assert load_scene("gen:4").name == "gen:4"
    assert load_scene("gen:4") is load_scene("gen:4")
    path = tmp_path / "mine.yaml"
    path.write_text((DATA / "tiny.yaml").read_text().replace("name: tiny", "name: mine"))
    assert load_scene(str(path)).name == "mine"
    with pytest.raises(FloorPlanError, match="does not exist"):
        load_scene(str(tmp_path / "absent.yaml"))


@pytest.mark.parametrize("bad", ["train_9", "gen:x", "gen:-1", "Test_A", ""])
def test_unknown_scene(bad: str) -> None:
    with pytest.raises(ValueError, match="train_1|seed"):
        load_scene(bad)


def test_unknown_scene_lists_valid_names() -> None:
    with pytest.raises(ValueError) as info:
        load_scene("office_9")
    for name in SCENE_NAMES + ("tiny", "gen:<seed>"):
        assert name in str(info.value)


def test_list_scenes() -> None:
    infos = {i.name: i for i in list_scenes()}
    assert list(infos) == list(SCENE_NAMES + DEV_SCENES)
    a = infos["test_A"]
    plan = load_scene("test_A")
    assert (a.split, a.n_spaces, a.n_doors, a.n_evaluation_starts) == (
        "test",
        len(plan.rooms),
        len(plan.doors),
        60,
    )
    assert a.floor_area_m2 == pytest.approx(sum(s.rect.width * s.rect.height for s in plan.rooms))
    assert infos["train_1"].n_evaluation_starts == 60 and infos["train_1"].description
