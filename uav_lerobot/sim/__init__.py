"""MuJoCo world: the drone, its controllers (ideal, quadrotor), the ray-cast camera, contacts.

Modules: :mod:`~uav_lerobot.sim.spec` (drone, camera and clock specs),
:mod:`~uav_lerobot.sim.world` (:class:`DroneWorld`), :mod:`~uav_lerobot.sim.controllers`
(ideal and quadrotor), :mod:`~uav_lerobot.sim.camera` (:class:`RayCamera`). The scene model
itself is built by :mod:`uav_lerobot.scenes.mjcf`.

The names below are exported lazily (PEP 562): ``scenes.mjcf`` imports ``sim.spec``, so an eager
import of the modules that depend on ``scenes.mjcf`` here would be circular.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from uav_lerobot.sim.spec import (
    DEFAULT_CAMERA,
    DEFAULT_CLOCK,
    DEFAULT_DRONE,
    CameraSpec,
    DroneSpec,
    SimClock,
)

_LAZY = {
    "DroneWorld": "uav_lerobot.sim.world",
    "RayCamera": "uav_lerobot.sim.camera",
    "LineScan": "uav_lerobot.sim.camera",
    "CONTROLLERS": "uav_lerobot.sim.controllers",
    "IdealController": "uav_lerobot.sim.controllers",
    "QuadrotorController": "uav_lerobot.sim.controllers",
    "CompiledScene": "uav_lerobot.scenes.mjcf",
    "build_mjcf": "uav_lerobot.scenes.mjcf",
    "compile_scene": "uav_lerobot.scenes.mjcf",
}

__all__ = [
    "DEFAULT_CAMERA",
    "DEFAULT_CLOCK",
    "DEFAULT_DRONE",
    "CameraSpec",
    "DroneSpec",
    "SimClock",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    """Import the lazily exported ``name`` from its module on first access."""
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
