"""Mirroring floor plans (y -> -y): valid scenes that look exactly like their mirror images."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.envs.scene_runtime import scene_runtime_factory
from uav_lerobot.mapping.explorable import explorable_mask
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.catalog import DEV_SCENES, SCENE_NAMES, load_scene
from uav_lerobot.scenes.schema import load_floor_plan
from uav_lerobot.scenes.transforms import (
    mirror_floor_plan,
    mirror_name,
    write_floor_plan,
    write_mirrored_scene,
)
from uav_lerobot.scenes.validation import validate_floor_plan
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_DRONE

SCENES = SCENE_NAMES + DEV_SCENES + ("gen:3",)


def test_mirror_name_is_an_involution() -> None:
    assert mirror_name("tiny") == "tiny_mirrored"
    assert mirror_name("tiny_mirrored") == "tiny"


def test_mirror_reflects_every_element() -> None:
    plan = load_scene("tiny")
    m = mirror_floor_plan(plan)
    assert m.name == "tiny_mirrored" and m.split == plan.split
    assert m.space("office").rect.as_list() == [0, -4, 5, 0]
    assert m.doors[0].center == (5, -2) and m.doors[0].rooms == plan.doors[0].rooms
    assert m.furniture[1].rect.as_list() == [8.4, -3.8, 8.9, -2.5]
    assert m.furniture[1].height == plan.furniture[1].height
    assert m.evaluation_starts.yaws_deg == (0, -90, -180, -270)
    b, mb = plan.bounds, m.bounds
    assert (mb.x0, mb.y0, mb.x1, mb.y1) == (b.x0, -b.y1, b.x1, -b.y0)


@pytest.mark.parametrize("name", SCENES)
def test_mirrored_scene_is_valid_and_mirrors_back(name: str) -> None:
    plan = load_scene(name)
    mirrored = mirror_floor_plan(plan)
    validate_floor_plan(mirrored)
    assert mirrored.name == f"{plan.name}_mirrored"
    assert mirror_floor_plan(mirrored) == plan
    assert mirrored != plan
    for (x, y, yaw), (mx, my, myaw) in zip(
        plan.evaluation_starts.poses(), mirrored.evaluation_starts.poses(), strict=True
    ):  # start i of the mirror is the mirror image of start i
        assert (mx, my) == (x, -y) and math.isclose(myaw, -yaw)


@pytest.mark.parametrize("name", SCENES)
def test_mirrored_grid_and_explorable_cells_are_mirror_images(name: str) -> None:
    plan, mirrored = load_scene(name), mirror_floor_plan(load_scene(name))
    spec, mspec = GridSpec.for_plan(plan), GridSpec.for_plan(mirrored)
    assert mspec.shape == spec.shape
    assert math.isclose(mspec.origin[1], -(spec.origin[1] + spec.ny * spec.resolution))
    mask = explorable_mask(plan, spec, flight_height=DEFAULT_DRONE.flight_height)
    mmask = explorable_mask(mirrored, mspec, flight_height=DEFAULT_DRONE.flight_height)
    np.testing.assert_array_equal(mmask, mask[::-1])  # same coverage denominator


def test_yaml_round_trip_is_loadable(tmp_path: Path) -> None:
    path = write_mirrored_scene("tiny", tmp_path)
    assert path == tmp_path / "tiny_mirrored.yaml"
    assert load_scene(str(path)) == mirror_floor_plan(load_scene("tiny"))
    odd = write_mirrored_scene("gen:3", tmp_path)  # names with ':' make a safe file name
    assert odd.name == "gen_3_mirrored.yaml"
    assert load_floor_plan(odd).name == "gen:3_mirrored"
    again = write_floor_plan(load_floor_plan(odd), tmp_path / "sub" / "again.yaml")
    assert load_floor_plan(again) == load_floor_plan(odd)


@pytest.mark.parametrize("name", SCENES)
def test_camera_sees_the_mirror_image(name: str, tmp_path: Path) -> None:
    """At mirrored poses the ray camera sees the original images reversed left-right."""
    make = scene_runtime_factory(DEFAULT_DRONE, "ideal", DEFAULT_CAMERA)
    rt, mrt = make(name), make(str(write_mirrored_scene(name, tmp_path)))
    z = DEFAULT_DRONE.flight_height
    for index in range(0, len(rt.plan.evaluation_starts.poses()), 7):
        x, y, yaw = rt.evaluation_start(index)
        mx, my, myaw = mrt.evaluation_start(index)
        assert (mx, my) == (x, -y)
        yaw += 0.123  # off the quarter turns too
        myaw -= 0.123
        depth, semantic = rt.camera.cast_image(rt.world.data, x, y, z, yaw)
        mdepth, msemantic = mrt.camera.cast_image(mrt.world.data, mx, my, z, myaw)
        np.testing.assert_allclose(mdepth, depth[:, ::-1], atol=1e-5)
        np.testing.assert_array_equal(msemantic, semantic[:, ::-1])
