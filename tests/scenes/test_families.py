"""Floor families ``gen:<family>:<seed>``: valid, deterministic, in their ranges, flyable; and
scene lists with ranges."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.scenes.catalog import MAX_RANGE_SCENES, load_scene, scene_list
from uav_lerobot.scenes.cli import main as scenes_main
from uav_lerobot.scenes.families import FAMILIES, generate_family_floor_plan
from uav_lerobot.scenes.generator import generate_floor_plan, metres
from uav_lerobot.scenes.schema import FloorPlan, parse_floor_plan
from uav_lerobot.scenes.spawns import sample_training_spawn, spawn_clearance_ok
from uav_lerobot.scenes.validation import validate_floor_plan

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
_EPS = 1e-9


def _sides(plan: FloorPlan, kind: str) -> list[tuple[float, float]]:
    return [
        tuple(sorted((s.rect.width, s.rect.height)))  # type: ignore[misc]
        for s in plan.rooms
        if s.kind == kind
    ]


def _check_shape(family: str, plan: FloorPlan) -> None:
    """The family's own ranges."""
    if family == "narrow":
        assert _sides(plan, "corridor") and not _sides(plan, "open")
    elif family == "hall":
        (hall,) = _sides(plan, "open")
        assert hall[0] >= 10 - _EPS and hall[1] <= 20 + _EPS
        pillars = [f for f in plan.furniture if f.semantic == "wall"]
        assert pillars and all(f.height == plan.ceiling_height for f in pillars)
        assert all(f.room == "hall" for f in pillars)
        assert _sides(plan, "room") and not _sides(plan, "corridor")
    elif family == "warren":
        rooms = _sides(plan, "room")
        assert len(rooms) == len(plan.rooms) >= 4
        assert all(short >= 2.5 - _EPS and long <= 4 + _EPS for short, long in rooms)
    else:
        corridors = _sides(plan, "corridor")
        assert all(1.5 - _EPS <= short <= 2.5 + _EPS for short, _ in corridors)
        assert all(long <= 30 + _EPS for _, long in corridors)
        assert max(long for _, long in corridors) >= 15 - _EPS


@settings(max_examples=6, deadline=None)
@given(family=st.sampled_from(sorted(FAMILIES)), seed=SEEDS)
def test_family_plans_are_valid_and_in_range(family: str, seed: int) -> None:
    plan = load_scene(f"gen:{family}:{seed}")
    assert plan.name == f"gen:{family}:{seed}" and plan.split == "generated"
    validate_floor_plan(parse_floor_plan(plan.to_dict(), "round-trip"))
    lo, hi = (metres(dm) for dm in FAMILIES[family].door_width_dm)
    assert all(lo - _EPS <= d.width <= hi + _EPS for d in plan.doors)
    _check_shape(family, plan)
    starts = plan.evaluation_starts
    assert starts is not None and len(starts.poses()) == 60
    assert all(spawn_clearance_ok(plan, x, y) for x, y in starts.positions)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        x, y, _yaw = sample_training_spawn(plan, rng)
        assert spawn_clearance_ok(plan, x, y)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_seeds_are_valid_and_reach_narrow_doors(family: str) -> None:
    plans = [generate_family_floor_plan(family, seed) for seed in range(12)]
    for plan in plans:
        validate_floor_plan(plan)
        _check_shape(family, plan)
    widths = {d.width for p in plans for d in p.doors}
    assert min(widths) == 0.9
    assert max(widths) == metres(FAMILIES[family].door_width_dm[1])


@settings(max_examples=4, deadline=None)
@given(family=st.sampled_from(sorted(FAMILIES)), seed=SEEDS)
def test_family_plans_are_deterministic(family: str, seed: int) -> None:
    a, b = generate_family_floor_plan(family, seed), generate_family_floor_plan(family, seed)
    assert a == b and a.to_dict() == b.to_dict()
    assert a.to_dict() != generate_family_floor_plan(family, seed + 1).to_dict()


@pytest.mark.parametrize("seed", [101, 301])
def test_families_share_no_layout_with_gen_floors(seed: int) -> None:
    held_out = {s.rect for s in generate_floor_plan(seed).rooms}
    for family in FAMILIES:
        rects = {s.rect for s in generate_family_floor_plan(family, seed).rooms}
        assert len(rects & held_out) <= 1, family  # at most a coincidental corridor


def test_warrens_have_narrow_doors_between_neighbours() -> None:
    plan = generate_family_floor_plan("warren", 5)
    assert len(plan.doors) >= len(plan.rooms) - 1  # a spanning tree, at least


@pytest.mark.parametrize("bad", ["gen:atrium:3", "gen:Hall:3", "gen::3"])
def test_unknown_family_is_a_one_line_error_naming_the_families(bad: str) -> None:
    with pytest.raises(ValueError) as info:
        load_scene(bad)
    message = str(info.value)
    assert "\n" not in message and "unknown floor family" in message
    assert all(family in message for family in FAMILIES)
    with pytest.raises(ValueError, match="narrow, hall, warren, corridor"):
        generate_family_floor_plan(bad.split(":")[1], 3)


@pytest.mark.parametrize("bad", ["gen:hall:x", "gen:hall:-1", "gen:hall:"])
def test_family_needs_an_integer_seed(bad: str) -> None:
    with pytest.raises(ValueError, match="non-negative integer"):
        load_scene(bad)


def test_unknown_scene_lists_the_families() -> None:
    with pytest.raises(ValueError, match="gen:<family>:<seed> \\(families: narrow"):
        load_scene("office_9")


def test_scene_list_expands_ranges() -> None:
    assert scene_list(" train_1, gen:narrow:3-5,,gen:7-8 ") == [
        "train_1",
        "gen:narrow:3",
        "gen:narrow:4",
        "gen:narrow:5",
        "gen:7",
        "gen:8",
    ]
    assert scene_list(["gen:hall:2-2", "test_A"]) == ["gen:hall:2", "test_A"]
    assert scene_list(None) == scene_list("") == []
    assert scene_list("my-floor.yaml,gen:5") == ["my-floor.yaml", "gen:5"]  # not a range


@pytest.mark.parametrize("bad", ["gen:warren:9-3", f"gen:0-{MAX_RANGE_SCENES}"])
def test_bad_range_is_a_one_line_error(bad: str) -> None:
    with pytest.raises(ValueError) as info:
        scene_list(f"train_1,{bad}")
    assert "\n" not in str(info.value) and f"scene range '{bad}'" in str(info.value)


def test_env_takes_a_range_and_the_cli_lists_it(capsys: pytest.CaptureFixture[str]) -> None:
    env = ExploreEnv(scene="train_1,gen:corridor:4-6")
    assert env.scene_names == ["train_1", "gen:corridor:4", "gen:corridor:5", "gen:corridor:6"]
    env.close()
    assert scenes_main(["list", "--scene=gen:hall:1-2,gen:warren:7"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert [r.split()[0] for r in rows[1:]] == ["gen:hall:1", "gen:hall:2", "gen:warren:7"]
    assert scenes_main(["list", "--scene=gen:hall:2-1"]) == 2
    assert "scene range 'gen:hall:2-1'" in capsys.readouterr().err


def test_cli_renders_a_family_floor(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "hall.png"
    assert scenes_main(["render", "--scene=gen:hall:3", f"--out={out}", "--px-per-m=10"]) == 0
    assert out.stat().st_size > 0 and "scene gen:hall:3" in capsys.readouterr().out


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_env_resets_and_flies_a_family_floor(family: str) -> None:
    name = f"gen:{family}:1000"
    env = ExploreEnv(scene=name, seed=0)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["scene"] == name
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.2], np.float32))
        assert np.isfinite(reward) and env.observation_space.contains(obs)
        if terminated or truncated:
            break
    obs, info = env.reset(options={"spawn": 59})
    assert info["scene"] == name
    env.close()
