"""Per-call cost (µs) of the simulator's primitives on one core.

Usage: ``python scripts/bench_primitives.py [--scene tiny] [--repeat 5]``. Prints the best of
``--repeat`` timings for the raw MuJoCo calls (64-ray ``mj_multiRay``, 25 substeps, a 48x64
cast) and for the project's wrappers (reset, ideal and quadrotor steps, line and image casts).
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import mujoco
import numpy as np

from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.scenes.mjcf import SCENE_GROUP, compile_scene
from uav_lerobot.sim.camera import RayCamera
from uav_lerobot.sim.controllers import IdealController
from uav_lerobot.sim.world import DroneWorld


def best_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Best mean time per call over ``repeat`` runs of ``number`` calls, in µs."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    """Run the benchmark and print one line per primitive."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="tiny", help="catalog name, gen:<seed> or a .yaml")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    scene = compile_scene(load_scene(args.scene))
    m = scene.model
    x, y = max(scene.plan.rooms, key=lambda s: s.rect.width * s.rect.height).rect.center
    world = DroneWorld(scene)
    world.reset(x, y, 0.3)
    data = world.data
    camera = RayCamera(scene)

    pnt = np.array([x, y, 1.2])
    az = camera.line_azimuths + 0.3
    vec = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1).ravel()
    geomid, dist = np.empty(64, np.int32), np.empty(64)
    groups = np.zeros(6, np.uint8)
    groups[SCENE_GROUP] = 1
    raw = mujoco.MjData(m)  # the world's state after reset: at rest, gravity cancelled
    mujoco.mj_copyData(raw, m, data)

    simulated = DroneWorld(scene)
    simulated._controller = IdealController(scene, always_simulate=True)
    simulated.reset(x, y, 0.3)
    quad = DroneWorld(scene, controller="quadrotor")
    quad.reset(x, y, 0.3)

    n, r = 2000, args.repeat
    rows = [
        (
            "mj_multiRay, 64 rays",
            best_us(
                lambda: mujoco.mj_multiRay(
                    m, data, pnt, vec, groups, 1, scene.drone_body_id, geomid, dist, None, 64, 4.0
                ),
                n,
                r,
            ),
        ),
        ("mj_step(nstep=25), body at rest", best_us(lambda: mujoco.mj_step(m, raw, 25), n // 4, r)),
        ("RayCamera.cast_line", best_us(lambda: camera.cast_line(data, x, y, 1.2, 0.3), n, r)),
        (
            "RayCamera.cast_image (48x64)",
            best_us(lambda: camera.cast_image(data, x, y, 1.2, 0.3), n // 20, r),
        ),
        ("DroneWorld.reset", best_us(lambda: world.reset(x, y, 0.3), n, r)),
        ("ideal step, clear of obstacles", best_us(lambda: world.step(0.0, 0.5), n, r)),
        ("ideal step, 25 substeps run", best_us(lambda: simulated.step(0.0, 0.5), n // 4, r)),
        ("quadrotor step (hover, yawing)", best_us(lambda: quad.step(0.0, 0.5), n // 20, r)),
    ]
    print(f"scene {args.scene}: {m.ngeom} geoms")
    for label, us in rows:
        print(f"  {label:<34s} {us:9.1f} µs  ({1e6 / us:8.0f} /s)")


if __name__ == "__main__":
    main()
