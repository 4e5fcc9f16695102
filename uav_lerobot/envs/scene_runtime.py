"""Everything the env keeps per scene: floor plan, MuJoCo world, camera, grids and spawns.

Building a scene (MJCF, explorable mask) is cached module-wide, so a second env on the same scene,
or a reset on the same scene, only resets state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uav_lerobot.envs.observations import MAP_CELL, MAP_SIZE
from uav_lerobot.mapping.egocentric import EgocentricMapper
from uav_lerobot.mapping.explorable import explorable_mask
from uav_lerobot.mapping.frontier_guide import FrontierGuide
from uav_lerobot.mapping.grid import GridSpec, OccupancyGrid
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.scenes.mjcf import compile_scene
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.scenes.spawns import TrainingSpawnSampler, evaluation_start
from uav_lerobot.sim.camera import RayCamera
from uav_lerobot.sim.spec import CameraSpec, DroneSpec
from uav_lerobot.sim.world import DroneWorld

#: World grid resolution (m).
GRID_RESOLUTION = 0.1


@dataclass
class SceneRuntime:
    """One scene's simulator state, owned by one env."""

    name: str
    plan: FloorPlan
    world: DroneWorld
    camera: RayCamera
    grid: OccupancyGrid
    mapper: EgocentricMapper
    guide: FrontierGuide
    room_rects: np.ndarray  # (n_spaces, 4): x0, y0, x1, y1
    spawns: TrainingSpawnSampler

    def room_index(self, x: float, y: float, hint: int = -1) -> int:
        """Index of the space containing ``(x, y)``, or -1 (in a wall or doorway)."""
        r = self.room_rects
        if 0 <= hint < len(r) and r[hint, 0] <= x <= r[hint, 2] and r[hint, 1] <= y <= r[hint, 3]:
            return hint
        inside = (r[:, 0] <= x) & (x <= r[:, 2]) & (r[:, 1] <= y) & (y <= r[:, 3])
        idx = np.flatnonzero(inside)
        return int(idx[0]) if idx.size else -1

    def sample_training_spawn(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A random training spawn: random room, clear of walls and furniture, random yaw."""
        return self.spawns.sample(rng)

    def evaluation_start(self, index: int) -> tuple[float, float, float]:
        """The scene's fixed evaluation start ``index``."""
        return evaluation_start(self.plan, index)


def scene_runtime_factory(
    drone: DroneSpec, controller: str, camera: CameraSpec
) -> Callable[[str], SceneRuntime]:
    """A function building a :class:`SceneRuntime` for a scene name with these settings."""

    def make(name: str) -> SceneRuntime:
        plan = load_scene(name)
        compiled = compile_scene(plan, drone)
        spec = GridSpec.for_plan(plan, resolution=GRID_RESOLUTION)
        explorable = explorable_mask(plan, spec, flight_height=drone.flight_height)
        rects = np.array([s.rect.as_list() for s in plan.rooms], dtype=np.float64)
        return SceneRuntime(
            name=name,
            plan=plan,
            world=DroneWorld(compiled, controller=controller, drone=drone),
            camera=RayCamera(compiled, camera),
            grid=OccupancyGrid(spec, explorable),
            mapper=EgocentricMapper(spec, size=MAP_SIZE, cell=MAP_CELL),
            guide=FrontierGuide(spec),
            room_rects=rects,
            spawns=TrainingSpawnSampler(plan),
        )

    return make
