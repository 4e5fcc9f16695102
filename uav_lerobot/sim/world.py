"""The drone world: one compiled scene, one ``MjData``, one controller, at the policy rate."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from uav_lerobot.scenes.mjcf import CompiledScene
from uav_lerobot.sim.controllers import Controller, make_controller, yaw_of_quat
from uav_lerobot.sim.spec import DEFAULT_CLOCK, DEFAULT_DRONE, DroneSpec, SimClock


class DroneWorld:
    """A drone flying in ``scene`` under ``controller`` (``"ideal"`` or ``"quadrotor"``).

    The model is shared (``scene.model``); this world owns its ``MjData``. Sensors use a
    yaw-only, gimbal-stabilised frame: :attr:`pose` reports yaw only, and the linear velocity is
    given in that heading frame.
    """

    def __init__(
        self,
        scene: CompiledScene,
        controller: str = "ideal",
        drone: DroneSpec = DEFAULT_DRONE,
        clock: SimClock = DEFAULT_CLOCK,
    ) -> None:
        self.scene = scene
        self.drone = drone
        self.clock = clock
        self.controller_name = controller
        self._model = scene.model
        self._data = mujoco.MjData(scene.model)
        self._controller: Controller = make_controller(controller, scene, drone, clock)
        joint = self._model.body_jntadr[scene.drone_body_id]
        self._qadr = int(self._model.jnt_qposadr[joint])
        self._vadr = int(self._model.jnt_dofadr[joint])
        self.reset(*scene.plan.bounds.center, 0.0)

    @property
    def model(self) -> mujoco.MjModel:
        """The shared MuJoCo model (do not modify)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """This world's MuJoCo data."""
        return self._data

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Reset the simulation and place the drone level at flight height at ``(x, y, yaw)``.

        Reuses the compiled model: ``mj_resetData``, the pose, ``mj_forward`` (tens of µs).
        """
        mujoco.mj_resetData(self._model, self._data)
        self._controller.reset(self._data, float(x), float(y), float(yaw))

    def step(self, forward: float, yaw_rate: float) -> bool:
        """Advance one policy step (``clock.substeps`` physics steps) with normalised actions.

        ``forward`` in [0, 1] scales ``drone.max_forward_speed``, ``yaw_rate`` in [-1, 1] scales
        ``drone.max_yaw_rate`` (values outside are clipped). Returns True if the drone touched
        the scene during any substep.
        """
        return self._controller.step(self._data, float(forward), float(yaw_rate))

    @property
    def pose(self) -> tuple[float, float, float, float]:
        """``(x, y, z, yaw)`` of the drone body centre, yaw in ``[-pi, pi]``."""
        x, y, z, qw, qx, qy, qz = self._data.qpos[self._qadr : self._qadr + 7].tolist()
        return (x, y, z, yaw_of_quat(qw, qx, qy, qz))

    @property
    def linear_velocity(self) -> np.ndarray:
        """Linear velocity (m/s, 3) in the heading frame: x forward, y left, z up."""
        vx, vy, vz = self._data.qvel[self._vadr : self._vadr + 3].tolist()
        yaw = self.pose[3]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * vx + s * vy, c * vy - s * vx, vz])

    @property
    def angular_velocity(self) -> np.ndarray:
        """Angular velocity (rad/s, 3) in the body frame (roll, pitch, yaw rates)."""
        return self._data.qvel[self._vadr + 3 : self._vadr + 6].copy()

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset (s)."""
        return float(self._data.time)
