"""The scene catalog: named floor plans shipped as package data, procedural ``gen:<seed>`` and
``gen:<family>:<seed>`` floors, and floor-plan files given by path; scene lists with ranges."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

from uav_lerobot.scenes.families import FAMILIES, generate_family_floor_plan
from uav_lerobot.scenes.generator import generate_floor_plan
from uav_lerobot.scenes.schema import FloorPlan, load_floor_plan

TRAIN_SCENES: tuple[str, ...] = ("train_1", "train_2", "train_3")
TEST_SCENES: tuple[str, ...] = ("test_A", "test_B", "test_C")
SCENE_NAMES: tuple[str, ...] = TRAIN_SCENES + TEST_SCENES
#: Development scenes: loadable and listed, but not part of the thesis catalog.
DEV_SCENES: tuple[str, ...] = ("tiny",)
GENERATED_PREFIX = "gen:"
#: The most floors one range (``gen:<family>:<first>-<last>``) may name.
MAX_RANGE_SCENES = 10_000
_RANGE = re.compile(r"(gen:(?:[^:]+:)?)(\d+)-(\d+)")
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
    return (
        f"{', '.join(SCENE_NAMES + DEV_SCENES)}, {GENERATED_PREFIX}<seed>, "
        f"{GENERATED_PREFIX}<family>:<seed> (families: {', '.join(FAMILIES)}) or a path to a .yaml"
    )


@lru_cache(maxsize=128)
def load_scene(name: str) -> FloorPlan:
    """The validated floor plan called ``name``: a catalog name (``train_1``... ``test_C``,
    ``tiny``), ``gen:<seed>`` (procedural office, integer seed >= 0), ``gen:<family>:<seed>``
    (a procedural floor family, see :mod:`uav_lerobot.scenes.families`) or a path to a
    ``.yaml`` file.

    Cached: repeated calls with the same name return the same object. Raises ``ValueError``
    (listing the valid names) for unknown names and ``FloorPlanError`` for bad files.
    """
    if name in SCENE_NAMES or name in DEV_SCENES:
        with resources.as_file(resources.files(_DATA_PACKAGE) / "data" / f"{name}.yaml") as path:
            return load_floor_plan(path)
    if name.startswith(GENERATED_PREFIX):
        family, sep, seed = name[len(GENERATED_PREFIX) :].rpartition(":")
        if sep and family not in FAMILIES:
            raise ValueError(
                f"scene '{name}': unknown floor family '{family}' (families: {', '.join(FAMILIES)})"
            )
        if not seed.isdigit():
            raise ValueError(f"scene '{name}': the seed must be a non-negative integer")
        if sep:
            return generate_family_floor_plan(family, int(seed))
        return generate_floor_plan(int(seed))
    if name.endswith((".yaml", ".yml")):
        return load_floor_plan(Path(name))
    raise ValueError(f"unknown scene '{name}'; valid scenes: {_valid_names()}")


def scene_list(scenes: str | Sequence[str] | None) -> list[str]:
    """The scene names of a comma-separated list (or a sequence of names), blanks dropped and
    every range ``gen:<first>-<last>`` or ``gen:<family>:<first>-<last>`` (both ends included)
    expanded into its floors: ``"train_1,gen:narrow:3-5"`` -> ``["train_1", "gen:narrow:3",
    "gen:narrow:4", "gen:narrow:5"]``. Names are not loaded here; ``ValueError`` for a range
    whose end is below its start or that names more than :data:`MAX_RANGE_SCENES` floors."""
    items = (scenes or "").split(",") if isinstance(scenes, str | None) else scenes
    out: list[str] = []
    for item in (s.strip() for s in items):
        match = _RANGE.fullmatch(item)
        if match is None:
            out += [item] if item else []
            continue
        prefix, first, last = match.group(1), int(match.group(2)), int(match.group(3))
        if not first <= last < first + MAX_RANGE_SCENES:
            raise ValueError(
                f"scene range '{item}': needs <first> <= <last> and at most "
                f"{MAX_RANGE_SCENES} floors, e.g. {prefix}1000-1049"
            )
        out += [f"{prefix}{seed}" for seed in range(first, last + 1)]
    return out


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
