"""Ray-cast camera: geometry, depth convention, clipping and semantic classes."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import uav_lerobot.scenes
from uav_lerobot.scenes.mjcf import CompiledScene, compile_scene
from uav_lerobot.scenes.schema import load_floor_plan, parse_floor_plan
from uav_lerobot.scenes.semantics import SemanticClass as C
from uav_lerobot.sim.camera import RayCamera
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_DRONE
from uav_lerobot.sim.world import DroneWorld

TINY = Path(uav_lerobot.scenes.__file__).parent / "data/tiny.yaml"
H = DEFAULT_DRONE.flight_height


def _room(name: str, x1: float, y1: float) -> CompiledScene:
    return compile_scene(
        parse_floor_plan(
            {"name": name, "split": "dev", "rooms": [{"id": "r", "rect": [0, 0, x1, y1]}]}
        )
    )


@pytest.fixture(scope="module")
def tiny() -> CompiledScene:
    return compile_scene(load_floor_plan(TINY))


def _data(scene: CompiledScene) -> mujoco.MjData:
    return DroneWorld(scene).data


def test_line_azimuths() -> None:
    cam = RayCamera(_room("az", 6, 4))
    az = cam.line_azimuths
    assert az.shape == (64,)
    j = np.arange(64)
    np.testing.assert_allclose(az, np.arctan((32 - (j + 0.5)) / DEFAULT_CAMERA.fx))
    assert math.degrees(az[0]) == pytest.approx(52.1, abs=0.1)  # leftmost, half FOV 52.55 deg
    np.testing.assert_allclose(az, -az[::-1])
    assert np.all(np.diff(az) < 0)


def test_depth_of_a_wall_faced_squarely() -> None:
    """East wall inner face at x = 5.94, 2.94 m ahead: z-depth constant across it."""
    scene = _room("square", 6, 4)
    cam = RayCamera(scene)
    data = _data(scene)
    line = cam.cast_line(data, 3.0, 2.0, H, 0.0)
    assert line.depth.dtype == np.float32 and line.ranges.dtype == np.float32
    assert line.semantic.dtype == np.uint8 and line.hit.dtype == bool
    # Columns whose rays reach the east wall before a side wall (1.94 m to each side).
    facing = np.abs(np.tan(cam.line_azimuths)) < 1.94 / 2.94
    assert facing.sum() > 30
    np.testing.assert_allclose(line.depth[facing], 2.94, atol=1e-5)
    np.testing.assert_allclose(
        line.ranges[facing], 2.94 / np.cos(cam.line_azimuths[facing]), atol=1e-5
    )
    assert line.hit.all() and (line.semantic == C.WALL).all()
    # Image: the same wall, z-depth constant over the rows that see it.
    depth, semantic = cam.cast_image(data, 3.0, 2.0, H, 0.0)
    wall = semantic == C.WALL
    assert wall[:, 32].sum() > 10
    np.testing.assert_allclose(depth[wall[:, 32], 32], 2.94, atol=1e-5)


def test_rotated_heading_and_height_offset() -> None:
    scene = _room("turned", 6, 4)
    data = _data(scene)
    # Facing north from y = 1: north wall inner face at y = 3.94.
    line = RayCamera(scene).cast_line(data, 3.0, 1.0, H, math.pi / 2)
    assert line.depth[31] == pytest.approx(2.94, abs=1e-5)
    # Raising the optical centre does not change a horizontal line's depth to a vertical wall.
    raised = RayCamera(scene, height_offset=0.3).cast_line(data, 3.0, 1.0, H, math.pi / 2)
    np.testing.assert_array_equal(raised.depth, line.depth)


def test_clipping_at_max_range() -> None:
    """A 30 x 30 m hall seen from its centre: nothing within 4 m on the horizontal line."""
    scene = _room("hall_cam", 30, 30)
    cam = RayCamera(scene)
    data = _data(scene)
    line = cam.cast_line(data, 15.0, 15.0, H, 0.3)
    assert not line.hit.any()
    assert (line.depth == 4.0).all() and (line.ranges == 4.0).all()
    assert (line.semantic == C.UNKNOWN).all()
    depth, semantic = cam.cast_image(data, 15.0, 15.0, H, 0.3)
    assert depth.shape == semantic.shape == (48, 64)
    assert depth.dtype == np.float32 and semantic.dtype == np.uint8
    # Lower rows see the floor, upper rows the ceiling; the band around the horizon is unknown.
    assert (semantic[-1] == C.FLOOR).all() and (semantic[0] == C.CEILING).all()
    assert (semantic[20:28] == C.UNKNOWN).all() and (depth[20:28] == 4.0).all()
    # Floor pixel (i, j): ray (1, u_j, t_i) in the camera frame meets the floor at z-depth
    # H / |t_i|; it is a hit when the Euclidean range H / |t_i| * |(1, u_j, t_i)| <= 4 m.
    u = (32 - (np.arange(64) + 0.5)) / DEFAULT_CAMERA.fx
    t = (24 - (np.arange(48) + 0.5)) / DEFAULT_CAMERA.fy
    lower = np.arange(48) >= 24
    z_depth = np.repeat(H / np.abs(t[lower])[:, None], 64, axis=1)
    euclid = z_depth * np.sqrt(1 + u[None, :] ** 2 + t[lower][:, None] ** 2)
    floor = euclid <= 4.0
    np.testing.assert_array_equal(semantic[lower] == C.FLOOR, floor)
    np.testing.assert_allclose(depth[lower][floor], z_depth[floor], rtol=1e-6)
    np.testing.assert_array_equal(depth[lower][~floor], 4.0)


def test_semantics_in_tiny(tiny: CompiledScene) -> None:
    """From the office facing the doorway at x = 5: walls, both jambs, and unknown beyond 4 m."""
    cam = RayCamera(tiny)
    data = _data(tiny)
    line = cam.cast_line(data, 2.5, 2.0, H, 0.0)
    assert line.semantic[0] == C.WALL and line.semantic[-1] == C.WALL
    door_cols = np.flatnonzero(line.semantic == C.DOOR)
    assert len(door_cols) >= 2 and door_cols.min() < 32 < door_cols.max()
    # Through the 1.2 m opening the meeting room's far wall is 6.5 m away: unknown.
    assert line.semantic[31] == C.UNKNOWN and line.depth[31] == 4.0 and not line.hit[31]
    # The jambs stand 0.02 m proud of the 0.12 m wall: their face is at x = 4.92.
    np.testing.assert_allclose(line.depth[door_cols], 4.92 - 2.5, atol=0.09)
    # Looking back at the desk (0.75 m high) from the other side of the office.
    _, semantic = cam.cast_image(data, 3.0, 0.8, H, math.pi)
    assert (semantic == C.UNLABELED).sum() > 20
    assert (semantic[:, 32][-10:] == C.UNLABELED).any()


def test_image_centre_rows_match_line(tiny: CompiledScene) -> None:
    """The line (elevation 0) lies between image rows 23 and 24 (elevations -/+0.9 deg)."""
    cam = RayCamera(tiny)
    data = _data(tiny)
    rng = np.random.default_rng(5)
    agree_depth, agree_class, n_both, total = 0, 0, 0, 0
    for _ in range(20):
        x, y, yaw = rng.uniform(0.5, 8.5), rng.uniform(0.5, 3.5), rng.uniform(-math.pi, math.pi)
        line = cam.cast_line(data, x, y, H, yaw)
        depth, semantic = cam.cast_image(data, x, y, H, yaw)
        centre = depth[23:25].mean(axis=0)
        both = line.hit & (semantic[23] != C.UNKNOWN) & (semantic[24] != C.UNKNOWN)
        agree_depth += int((np.abs(centre - line.depth)[both] < 0.05).sum())
        n_both += int(both.sum())
        agree_class += int((semantic[23] == line.semantic).sum())
        total += 64
    assert n_both > 0.5 * total
    assert agree_depth > 0.95 * n_both
    assert agree_class > 0.95 * total


def test_drone_and_visual_geoms_are_invisible(tiny: CompiledScene) -> None:
    """Rays start inside the drone's own hull; they never report a drone geom."""
    world = DroneWorld(tiny)
    world.reset(2.5, 2.0, 0.0)
    cam = RayCamera(tiny)
    depth, _ = cam.cast_image(world.data, *world.pose)
    assert (depth > DEFAULT_DRONE.half_size[0]).all()
