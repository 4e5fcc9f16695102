"""Controller maths: unicycle integration, rotor allocation, quadrotor stability and tracking."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from uav_lerobot.scenes.mjcf import MAX_ROTOR_THRUST, CompiledScene, compile_scene
from uav_lerobot.scenes.schema import parse_floor_plan
from uav_lerobot.sim.controllers import (
    allocation_matrix,
    unicycle_arc,
    wrap_angle,
    yaw_of_quat,
)
from uav_lerobot.sim.spec import DEFAULT_DRONE
from uav_lerobot.sim.world import DroneWorld

CENTRE = 15.0
H = DEFAULT_DRONE.flight_height


@pytest.fixture(scope="module")
def hall() -> CompiledScene:
    """One empty 30 x 30 m room."""
    return compile_scene(
        parse_floor_plan(
            {"name": "hall30", "split": "dev", "rooms": [{"id": "hall", "rect": [0, 0, 30, 30]}]}
        )
    )


def _tilt(world: DroneWorld) -> float:
    """Angle between the body z axis and the world vertical (rad)."""
    _, _, _, _, qx, qy, _ = world.data.qpos.tolist()
    return math.acos(min(1.0, 1 - 2 * (qx * qx + qy * qy)))


@pytest.mark.parametrize(
    ("v", "w"), [(1.0, 1.0), (0.7, -0.3), (1.0, 0.0), (0.0, 1.0), (0.4, 1e-12)]
)
def test_unicycle_arc_matches_fine_euler(v: float, w: float) -> None:
    x, y, yaw = 1.0, -2.0, 0.7
    n = 100_000
    dt = 0.25 / n
    for _ in range(n):
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        yaw += w * dt
    ax, ay, ayaw = unicycle_arc(1.0, -2.0, 0.7, v, w, 0.25)
    assert math.hypot(ax - x, ay - y) < 1e-5
    assert ayaw == pytest.approx(yaw, abs=1e-9)


def test_angle_helpers() -> None:
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        assert yaw_of_quat(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)) == pytest.approx(yaw)


def test_allocation_matrix_is_what_mujoco_applies(hall: CompiledScene) -> None:
    """Rotor thrusts through the MuJoCo site actuators give exactly A @ f (level, yaw 0)."""
    a = allocation_matrix()
    assert np.linalg.matrix_rank(a) == 4
    m = hall.model
    data = mujoco.MjData(m)
    data.qpos[:3] = (CENTRE, CENTRE, H)
    data.ctrl[:] = (1.0, 2.0, 3.5, 0.5)
    mujoco.mj_forward(m, data)
    # Free joint: force in world coordinates, moment in body coordinates (= world here).
    wrench = data.qfrc_actuator[[2, 3, 4, 5]]
    np.testing.assert_allclose(wrench, a @ data.ctrl, atol=1e-12)
    np.testing.assert_allclose(data.qfrc_actuator[:2], 0.0, atol=1e-12)


def test_hover_holds_position(hall: CompiledScene) -> None:
    world = DroneWorld(hall, controller="quadrotor")
    world.reset(CENTRE, CENTRE, 0.5)
    for _ in range(40):
        assert world.step(0.0, 0.0) is False
    x, y, z, yaw = world.pose
    assert math.hypot(x - CENTRE, y - CENTRE) < 1e-3
    assert abs(z - H) < 1e-3 and abs(yaw - 0.5) < 1e-3
    assert np.all(world.data.ctrl == pytest.approx(DEFAULT_DRONE.mass * 9.81 / 4, rel=1e-3))


def test_steady_tracking(hall: CompiledScene) -> None:
    """A constant forward + yaw command is tracked: speed, yaw rate, altitude."""
    world = DroneWorld(hall, controller="quadrotor")
    world.reset(CENTRE, CENTRE, 0.0)
    for _ in range(16):
        world.step(0.8, 0.6)
    v = world.linear_velocity
    assert v[0] == pytest.approx(0.8, abs=0.01)
    assert abs(v[1]) < 0.02 and abs(v[2]) < 0.01
    assert world.angular_velocity[2] == pytest.approx(0.6, abs=0.01)
    assert abs(world.pose[2] - H) < 0.01


def test_random_commands_stay_stable(hall: CompiledScene) -> None:
    """60 s of random simultaneous forward + yaw commands, a new one every 0.25 s.

    Commands are uniform; only the sign of the yaw rate is steered towards the room centre
    when the drone is more than 8 m from it, so that the flight stays inside the room.
    """
    rng = np.random.default_rng(0)
    world = DroneWorld(hall, controller="quadrotor")
    world.reset(CENTRE, CENTRE, 0.0)
    speed_errors = []
    for _ in range(240):
        f, r = rng.uniform(0, 1), rng.uniform(-1, 1)
        x, y, _, yaw = world.pose
        if math.hypot(x - CENTRE, y - CENTRE) > 8.0:
            r = math.copysign(r, wrap_angle(math.atan2(CENTRE - y, CENTRE - x) - yaw))
        assert world.step(f, r) is False
        assert abs(world.pose[2] - H) < 0.05
        assert _tilt(world) < math.radians(30)
        assert np.all(world.data.ctrl <= MAX_ROTOR_THRUST) and np.all(world.data.ctrl >= 0)
        speed_errors.append(world.linear_velocity[0] - f)
    # The speed loop's 0.2 s time constant against a new command every 0.25 s.
    assert np.mean(np.abs(speed_errors)) < 0.2
    assert np.max(np.abs(speed_errors)) < 0.6


def test_quadrotor_collides_with_walls(hall: CompiledScene) -> None:
    world = DroneWorld(hall, controller="quadrotor")
    world.reset(28.5, CENTRE, 0.0)
    hits = [world.step(1.0, 0.0) for _ in range(12)]
    assert any(hits)
    assert world.pose[0] < 30.0 - 0.06
