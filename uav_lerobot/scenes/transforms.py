"""Geometric transforms of floor plans: the left-right mirror used by data augmentation.

Mirroring reflects the world about the x axis (``y -> -y``, ``yaw -> -yaw``). A drone flying
pose ``(x, y, yaw)`` in a plan sees, in the mirrored plan at ``(x, -y, -yaw)``, exactly its
original view reversed left-right: this is what lets a flipped episode be replayed
(:func:`uav_lerobot.data.augment.flip_frame`, ``docs/augmentation.md``).
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import yaml

from uav_lerobot.scenes.schema import (
    Door,
    EvaluationStarts,
    FloorPlan,
    Furniture,
    Rect,
    Space,
    Wall,
)

#: Suffix of a mirrored plan's name; mirroring a mirrored plan removes it again.
MIRRORED_SUFFIX = "_mirrored"


def mirror_name(name: str) -> str:
    """The name of the mirror image of scene ``name``: ``<name>_mirrored``, or ``name`` without
    its suffix when it already is a mirror image (so mirroring twice gives the name back)."""
    if name.endswith(MIRRORED_SUFFIX):
        return name[: -len(MIRRORED_SUFFIX)]
    return name + MIRRORED_SUFFIX


def _point(p: tuple[float, float]) -> tuple[float, float]:
    return (p[0], -p[1] + 0.0)  # + 0.0: no negative zeros in the file


def _rect(r: Rect) -> Rect:
    return Rect(r.x0, -r.y1 + 0.0, r.x1, -r.y0 + 0.0)


def mirror_floor_plan(plan: FloorPlan) -> FloorPlan:
    """The plan reflected about the world x axis (``y -> -y``), named :func:`mirror_name`.

    Spaces, doors, partition walls and furniture are reflected (ids, classes, heights and order
    kept, so room indices and evaluation start indices are the same); evaluation start yaws
    become ``-yaw`` (``90`` -> ``-90``). The result is valid whenever ``plan`` is, and
    mirroring twice gives ``plan`` back.
    """
    starts = plan.evaluation_starts
    return replace(
        plan,
        name=mirror_name(plan.name),
        rooms=tuple(Space(s.id, s.kind, _rect(s.rect)) for s in plan.rooms),
        doors=tuple(Door(d.id, d.rooms, _point(d.center), d.width) for d in plan.doors),
        walls=tuple(
            Wall(w.id, _point(w.start), _point(w.end), w.semantic, w.thickness) for w in plan.walls
        ),
        furniture=tuple(
            Furniture(f.id, f.room, _rect(f.rect), f.height, f.semantic) for f in plan.furniture
        ),
        evaluation_starts=None
        if starts is None
        else EvaluationStarts(
            tuple(_point(p) for p in starts.positions), tuple(-a + 0.0 for a in starts.yaws_deg)
        ),
        source=f"mirror of {plan.source}",
    )


def write_floor_plan(plan: FloorPlan, path: str | Path) -> Path:
    """Write ``plan`` as a floor-plan YAML file (``to_dict``) that ``load_scene`` and the env's
    ``scene=`` accept; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(plan.to_dict(), sort_keys=False))
    return path


def write_mirrored_scene(scene: str, directory: str | Path) -> Path:
    """Mirror scene ``scene`` (any name ``load_scene`` accepts) into
    ``<directory>/<mirrored name>.yaml``; pass the returned path as the env's ``scene=``."""
    from uav_lerobot.scenes.catalog import load_scene

    plan = mirror_floor_plan(load_scene(scene))
    filename = re.sub(r"[^A-Za-z0-9_.-]", "_", plan.name) + ".yaml"
    return write_floor_plan(plan, Path(directory) / filename)
