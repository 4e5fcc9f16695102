"""The scene catalog: named floor plans shipped as package data, procedural ``gen:<seed>``
floors, and floor-plan files given by path."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

from uav_lerobot.scenes.generator import generate_floor_plan
from uav_lerobot.scenes.schema import FloorPlan, load_floor_plan

TRAIN_SCENES: tuple[str, ...] = ("train_1", "train_2", "train_3")
TEST_SCENES: tuple[str, ...] = ("test_A", "test_B", "test_C")
SCENE_NAMES: tuple[str, ...] = TRAIN_SCENES + TEST_SCENES
#: Development scenes: loadable and listed, but not part of the thesis catalog.
DEV_SCENES: tuple[str, ...] = ("tiny",)
GENERATED_PREFIX = "gen:"
_DATA_PACKAGE = "uav_lerobot.scenes"


@dataclass(frozen=True)
class SceneInfo:
    """A one-line summary of a scene, as printed by ``uav-scenes list``."""

    name: str
    split: str
    n_spaces: int
    n_doors: int
    floor_area_m2: float
    n_evaluation_starts: int
    description: str


def _valid_names() -> str:
    return f"{', '.join(SCENE_NAMES + DEV_SCENES)}, {GENERATED_PREFIX}<seed> or a path to a .yaml"


@lru_cache(maxsize=128)
def load_scene(name: str) -> FloorPlan:
    """The validated floor plan called ``name``: a catalog name (``train_1``... ``test_C``,
    ``tiny``), ``gen:<seed>`` (procedural, integer seed >= 0) or a path to a ``.yaml`` file.

    Cached: repeated calls with the same name return the same object. Raises ``ValueError``
    (listing the valid names) for unknown names and ``FloorPlanError`` for bad files.
    """
    if name in SCENE_NAMES or name in DEV_SCENES:
        with resources.as_file(resources.files(_DATA_PACKAGE) / "data" / f"{name}.yaml") as path:
            return load_floor_plan(path)
    if name.startswith(GENERATED_PREFIX):
        seed = name[len(GENERATED_PREFIX) :]
        if not seed.isdigit():
            raise ValueError(f"scene '{name}': the seed must be a non-negative integer")
        return generate_floor_plan(int(seed))
    if name.endswith((".yaml", ".yml")):
        return load_floor_plan(Path(name))
    raise ValueError(f"unknown scene '{name}'; valid scenes: {_valid_names()}")


def scene_info(name: str) -> SceneInfo:
    """Summary of scene ``name`` (any name :func:`load_scene` accepts)."""
    plan = load_scene(name)
    starts = plan.evaluation_starts
    return SceneInfo(
        name=name,
        split=plan.split,
        n_spaces=len(plan.rooms),
        n_doors=len(plan.doors),
        floor_area_m2=round(sum(s.rect.width * s.rect.height for s in plan.rooms), 1),
        n_evaluation_starts=len(starts.poses()) if starts is not None else 0,
        description=plan.description,
    )


def list_scenes() -> list[SceneInfo]:
    """Summaries of the catalog scenes (training, test) followed by the development scenes."""
    return [scene_info(n) for n in SCENE_NAMES + DEV_SCENES]
