"""MJCF builder and compiled-scene cache."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import uav_lerobot.scenes
from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.mjcf import (
    DRONE_BODY,
    ROTOR_NAMES,
    build_mjcf,
    compile_scene,
    plan_key,
)
from uav_lerobot.scenes.schema import FloorPlan, load_floor_plan
from uav_lerobot.scenes.semantics import SemanticClass
from uav_lerobot.sim.spec import DEFAULT_DRONE, DroneSpec
from uav_lerobot.sim.world import DroneWorld

TINY = Path(uav_lerobot.scenes.__file__).parent / "data/tiny.yaml"


@pytest.fixture(scope="module")
def plan() -> FloorPlan:
    return load_floor_plan(TINY)


def test_document_structure(plan: FloorPlan) -> None:
    root = ET.fromstring(build_mjcf(plan))
    assert root.tag == "mujoco"
    assert root.find("compiler") is not None
    option = root.find("option")
    assert option is not None and float(option.get("timestep")) == 0.01
    classes = {d.get("class") for d in root.iter("default")}
    assert {"wall", "door", "floor", "ceiling", "unlabeled"} <= classes
    world = root.find("worldbody")
    geoms = {g.get("name"): g.get("class") for g in world.findall("geom")}
    for box in scene_boxes(plan):
        assert geoms[box.name] == box.semantic.name.lower()
    drone = world.find("body")
    assert drone.get("name") == DRONE_BODY
    assert drone.find("freejoint") is not None
    sites = {s.get("name") for s in drone.findall("site")}
    assert sites == {*ROTOR_NAMES, "camera"}


def test_semantics_and_drone_geoms(plan: FloorPlan) -> None:
    scene = compile_scene(plan)
    m = scene.model
    assert scene.geom_semantic.dtype == np.int8 and scene.geom_semantic.shape == (m.ngeom,)
    for box in scene_boxes(plan):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, box.name)
        assert scene.geom_semantic[gid] == box.semantic
    assert set(scene.drone_geom_ids) == set(np.flatnonzero(scene.geom_semantic == -1))
    assert all(m.geom_bodyid[g] == scene.drone_body_id for g in scene.drone_geom_ids)
    assert (scene.geom_semantic[scene.geom_semantic >= 0] < SemanticClass.UNKNOWN).all()


def test_drone_physical_properties(plan: FloorPlan) -> None:
    scene = compile_scene(plan)
    m = scene.model
    body = scene.drone_body_id
    assert m.body_mass[body] == pytest.approx(DEFAULT_DRONE.mass)
    hull = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "drone_hull")
    np.testing.assert_allclose(m.geom_size[hull], DEFAULT_DRONE.half_size)
    # The rotor discs (the widest visual parts) stay inside the envelope the hull covers.
    half_x, half_y, _ = DEFAULT_DRONE.half_size
    for name in ROTOR_NAMES:
        disc = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{name}_disc")
        x, y, _ = m.geom_pos[disc]
        radius = m.geom_size[disc, 0]
        assert abs(x) + radius <= half_x and abs(y) + radius <= half_y


def test_the_hull_is_the_drones_and_each_drone_compiles_its_own_scene(plan: FloorPlan) -> None:
    box = compile_scene(plan)
    cylinder = compile_scene(plan, DroneSpec(hull="cylinder"))
    assert cylinder is not box and compile_scene(plan, DroneSpec(hull="cylinder")) is cylinder
    for scene, geom_type, size in (
        (box, mujoco.mjtGeom.mjGEOM_BOX, DEFAULT_DRONE.half_size),
        (cylinder, mujoco.mjtGeom.mjGEOM_CYLINDER, (0.275, 0.05, 0.0)),
    ):
        hull = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "drone_hull")
        assert scene.model.geom_type[hull] == geom_type
        np.testing.assert_allclose(scene.model.geom_size[hull], size)
    with pytest.raises(ValueError, match="hull must be one of box, cylinder"):
        DroneSpec(hull="sphere")
    with pytest.raises(ValueError, match="square footprint"):
        DroneSpec(size=(0.6, 0.4, 0.1), hull="cylinder")


def test_collision_filter(plan: FloorPlan) -> None:
    """Drone-vs-world pairs collide; world-vs-world pairs can never be generated."""
    scene = compile_scene(plan)
    m = scene.model
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    hull = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "drone_hull")

    def pair(a: int, b: int) -> bool:
        return bool(
            (m.geom_contype[a] & m.geom_conaffinity[b])
            or (m.geom_contype[b] & m.geom_conaffinity[a])
        )

    assert all(pair(hull, g) for g in world)
    assert not any(pair(a, b) for a in world for b in world)
    assert not any(pair(g, w) for g in scene.drone_geom_ids if g != hull for w in world)


def test_compile_cache(plan: FloorPlan) -> None:
    first = compile_scene(plan)
    t0 = time.perf_counter()
    again = compile_scene(plan)
    cached_ms = (time.perf_counter() - t0) * 1e3
    assert again is first
    # An equal plan loaded again hits the same entry.
    assert compile_scene(load_floor_plan(TINY)) is first
    assert plan_key(plan) == plan_key(load_floor_plan(TINY))
    print(f"cached compile_scene: {cached_ms:.3f} ms")


def test_reset_reuses_model(plan: FloorPlan) -> None:
    scene = compile_scene(plan)
    world = DroneWorld(scene)
    for _ in range(3):
        world.step(1.0, 0.5)
    t0 = time.perf_counter()
    world.reset(2.5, 2.5, 0.0)
    print(f"reset: {(time.perf_counter() - t0) * 1e6:.0f} us")
    assert world.model is scene.model
    assert world.pose == pytest.approx((2.5, 2.5, DEFAULT_DRONE.flight_height, 0.0))
