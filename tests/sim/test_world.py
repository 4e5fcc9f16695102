"""DroneWorld API and the ideal controller's contact detection."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import uav_lerobot.scenes
from uav_lerobot.scenes.mjcf import CompiledScene, compile_scene
from uav_lerobot.scenes.schema import load_floor_plan, parse_floor_plan
from uav_lerobot.sim.controllers import IdealController, has_penetrating_contact, unicycle_arc
from uav_lerobot.sim.spec import DEFAULT_CLOCK, DEFAULT_DRONE, DroneSpec, SimClock
from uav_lerobot.sim.world import DroneWorld

TINY = Path(uav_lerobot.scenes.__file__).parent / "data/tiny.yaml"
HALF = DEFAULT_DRONE.half_size[0]  # 0.275 m
WALL_HALF = 0.06
H = DEFAULT_DRONE.flight_height


@pytest.fixture(scope="module")
def tiny() -> CompiledScene:
    return compile_scene(load_floor_plan(TINY))


@pytest.fixture(scope="module")
def box_room() -> CompiledScene:
    """A 6 x 4 m room with a 0.12 m partition wall along x = 3 from y = 0 to y = 2.5."""
    return compile_scene(
        parse_floor_plan(
            {
                "name": "box_room",
                "split": "dev",
                "rooms": [{"id": "r", "kind": "room", "rect": [0, 0, 6, 4]}],
                "walls": [{"id": "p", "from": [3, 0], "to": [3, 2.5]}],
            }
        )
    )


def _simulated(scene: CompiledScene) -> DroneWorld:
    """A world whose ideal controller always runs the 25 substeps (no clearance shortcut)."""
    world = DroneWorld(scene)
    world._controller = IdealController(scene, always_simulate=True)
    return world


def test_reset_pose_and_state(tiny: CompiledScene) -> None:
    world = DroneWorld(tiny)
    world.step(1.0, 1.0)
    world.reset(2.5, 2.0, 1.0)
    assert world.pose == pytest.approx((2.5, 2.0, H, 1.0), abs=1e-12)
    np.testing.assert_array_equal(world.data.qpos[4:6], 0.0)  # level: no roll, no pitch
    np.testing.assert_array_equal(world.linear_velocity, 0.0)
    np.testing.assert_array_equal(world.angular_velocity, 0.0)
    assert world.time_s == 0.0
    assert world.model is tiny.model and isinstance(world.data, mujoco.MjData)


def test_step_time_and_velocities(tiny: CompiledScene) -> None:
    world = DroneWorld(tiny)
    world.reset(2.5, 2.0, 0.3)
    assert world.step(0.5, -0.5) is False
    assert world.time_s == DEFAULT_CLOCK.policy_dt
    np.testing.assert_allclose(world.linear_velocity, [0.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(world.angular_velocity, [0.0, 0.0, -0.5], atol=1e-12)


def test_actions_are_clipped(tiny: CompiledScene) -> None:
    world = DroneWorld(tiny)
    world.reset(2.5, 2.0, 0.0)
    world.step(3.0, -7.0)
    expected = unicycle_arc(2.5, 2.0, 0.0, 1.0, -1.0, DEFAULT_CLOCK.policy_dt)
    assert world.pose[:2] == pytest.approx(expected[:2], abs=1e-12)
    assert world.pose[3] == pytest.approx(expected[2], abs=1e-12)
    world.reset(2.5, 2.0, 0.0)
    world.step(-1.0, 0.0)
    assert world.pose[:2] == pytest.approx((2.5, 2.0), abs=1e-12)


def test_bad_arguments(tiny: CompiledScene) -> None:
    with pytest.raises(ValueError, match="unknown controller"):
        DroneWorld(tiny, controller="rocket")
    with pytest.raises(ValueError, match="physics_dt"):
        DroneWorld(tiny, clock=SimClock(physics_dt=0.005, substeps=50))


def test_end_pose_matches_unicycle(tiny: CompiledScene) -> None:
    """Many random steps in the open: pose equals the analytic arc, at flight height, level."""
    rng = np.random.default_rng(1)
    for world in (DroneWorld(tiny), _simulated(tiny)):
        world.reset(2.5, 2.2, 0.0)
        x, y, yaw = 2.5, 2.2, 0.0
        for _ in range(40):
            f, r = rng.uniform(0, 0.2), rng.uniform(-1, 1)
            assert world.step(f, r) is False
            x, y, yaw = unicycle_arc(x, y, yaw, f, r, DEFAULT_CLOCK.policy_dt)
            px, py, pz, pyaw = world.pose
            assert math.hypot(px - x, py - y) < 1e-3
            assert abs(math.remainder(pyaw - yaw, 2 * math.pi)) < 1e-9
            assert pz == H
            assert world.data.qpos[4] == 0.0 and world.data.qpos[5] == 0.0


def test_wall_contact_on_the_touching_step(box_room: CompiledScene) -> None:
    """The east wall's inner face is at x = 5.94; the hull front is x + 0.275."""
    face = 6.0 - WALL_HALF
    for world in (DroneWorld(box_room), _simulated(box_room)):
        # First touch in the 10th substep of the second step.
        world.reset(face - HALF - 0.25 - 0.1, 1.0, 0.0)
        assert world.step(1.0, 0.0) is False
        assert world.step(1.0, 0.0) is True
        assert world.pose[0] < face - HALF + 0.01  # pushed back, not 0.15 m into the wall
        # The hull ends 0.1 mm short of the wall: no contact; 0.1 mm into it: contact.
        world.reset(face - HALF - 0.25 - 1e-4, 1.0, 0.0)
        assert world.step(1.0, 0.0) is False
        world.reset(face - HALF - 0.25 + 1e-4, 1.0, 0.0)
        assert world.step(1.0, 0.0) is True


def test_no_tunnelling_through_partition(box_room: CompiledScene) -> None:
    """Pushing into the 0.12 m partition at x = 3 at full speed never gets the drone across."""
    for start, yaw, side in ((1.5, 0.0, -1), (4.5, math.pi, 1)):
        world = _simulated(box_room)
        world.reset(start, 1.0, yaw)
        hits = [world.step(1.0, 0.0) for _ in range(40)]
        assert any(hits)
        x = world.pose[0]
        assert side * (x - 3.0) > WALL_HALF + HALF - 0.05
        # Turning while pressed against the wall (corners sweep) still never crosses it.
        for _ in range(20):
            world.step(1.0, 1.0)
            assert side * (world.pose[0] - 3.0) > 0.0


def test_only_the_box_hulls_corners_hit_a_wall_in_a_turn_in_place() -> None:
    """0.30 m from the east wall's face: a turn in place swings the box's corners (0.389 m) into
    it, the inscribed cylinder (0.275 m) turns freely; both stop at the same face head-on."""
    plan = parse_floor_plan(
        {
            "name": "hull_room",
            "split": "dev",
            "rooms": [{"id": "r", "kind": "room", "rect": [0, 0, 6, 4]}],
        }
    )
    face = 6.0 - WALL_HALF
    hits = {}
    for hull in ("box", "cylinder"):
        scene = compile_scene(plan, DroneSpec(hull=hull))
        world = DroneWorld(scene, drone=DroneSpec(hull=hull))
        world.reset(face - 0.30, 2.0, 0.0)
        hits[hull] = any(world.step(0.0, 1.0) for _ in range(int(2 * math.pi / 0.25) + 1))
        world.reset(face - HALF - 0.25 + 1e-3, 2.0, 0.0)  # 1 mm short of the face after a step
        assert world.step(1.0, 0.0) is True
        world.reset(face - HALF - 0.25 - 1e-3, 2.0, 0.0)
        assert world.step(1.0, 0.0) is False
    assert hits == {"box": True, "cylinder": False}


def test_parallel_flight_near_wall_is_free(box_room: CompiledScene) -> None:
    """Along the north wall (inner face y = 3.94) with 5 cm and 1 mm gaps: no contact."""
    for gap in (0.05, 0.001):
        for world in (DroneWorld(box_room), _simulated(box_room)):
            world.reset(0.5, 4.0 - WALL_HALF - HALF - gap, 0.0)
            assert not any(world.step(1.0, 0.0) for _ in range(20))
            assert world.pose[0] == pytest.approx(5.5)


def _reference_contact(scene: CompiledScene, data: mujoco.MjData, f: float, r: float) -> bool:
    """Ground truth: the same chord flight, one substep at a time, any contact in any substep."""
    m = scene.model
    ref = mujoco.MjData(m)
    mujoco.mj_copyData(ref, m, data)
    x0, y0, _ = ref.qpos[:3]
    yaw0 = 2 * math.atan2(ref.qpos[6], ref.qpos[3])
    t = DEFAULT_CLOCK.policy_dt
    x1, y1, _ = unicycle_arc(x0, y0, yaw0, f, r, t)
    ref.qvel[:] = ((x1 - x0) / t, (y1 - y0) / t, 0, 0, 0, r)
    touched = False
    for _ in range(DEFAULT_CLOCK.substeps):
        mujoco.mj_step(m, ref)
        touched |= has_penetrating_contact(ref)
    mujoco.mj_forward(m, ref)
    return touched or has_penetrating_contact(ref)


def test_velocity_change_detects_every_substep_contact(tiny: CompiledScene) -> None:
    """Compare the nstep=25 velocity-change test with a substep-by-substep contact check."""
    rng = np.random.default_rng(7)
    world = DroneWorld(tiny)
    n_cases = n_contacts = 0
    while n_cases < 300:
        # Starts within reach of the walls and door jambs (but not inside them).
        x, y = rng.uniform(0.3, 8.7), rng.uniform(0.3, 3.7)
        if not 0.25 < world._controller.clearance(x, y) < 0.6:
            continue
        world.reset(x, y, rng.uniform(-math.pi, math.pi))
        if has_penetrating_contact(world.data):
            continue
        f, r = rng.uniform(0, 1), rng.uniform(-1, 1)
        expected = _reference_contact(tiny, world.data, f, r)
        n_cases += 1
        n_contacts += expected
        assert world.step(f, r) is expected
    assert 30 < n_contacts < 270


def test_shortcut_matches_simulation(tiny: CompiledScene) -> None:
    """Skipping substeps far from obstacles changes nothing, bit for bit."""
    rng = np.random.default_rng(3)
    fast, slow = DroneWorld(tiny), _simulated(tiny)
    for world in (fast, slow):
        world.reset(2.5, 2.6, 0.0)
    n_hits = 0
    for _ in range(200):
        f, r = rng.uniform(0, 1), rng.uniform(-1, 1)
        hit = fast.step(f, r)
        n_hits += hit
        assert slow.step(f, r) is hit
        np.testing.assert_array_equal(fast.data.qpos, slow.data.qpos)
        np.testing.assert_array_equal(fast.data.qvel, slow.data.qvel)
        if hit:
            yaw = rng.uniform(-math.pi, math.pi)
            for world in (fast, slow):
                world.reset(2.5, 2.6, yaw)
    assert n_hits > 3


@pytest.mark.parametrize("controller", ["ideal", "quadrotor"])
def test_determinism(tiny: CompiledScene, controller: str) -> None:
    rng = np.random.default_rng(11)
    commands = rng.uniform([0, -1], [1, 1], size=(60, 2))
    runs = []
    for _ in range(2):
        world = DroneWorld(tiny, controller=controller)
        world.reset(2.5, 2.6, 0.4)
        trajectory = []
        for f, r in commands:
            hit = world.step(f, r)
            trajectory.append((hit, world.data.qpos.copy(), world.data.qvel.copy()))
            if hit:
                world.reset(2.5, 2.6, 0.4)
        runs.append(trajectory)
    for (h1, q1, v1), (h2, q2, v2) in zip(*runs, strict=True):
        assert h1 == h2
        np.testing.assert_array_equal(q1, q2)
        np.testing.assert_array_equal(v1, v2)
