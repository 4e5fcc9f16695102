"""Floor-plan schema: the human-editable YAML format for office scenes, and its parser.

A floor plan is a set of axis-aligned rectangular spaces (rooms, corridors, open spaces) whose
edges are wall centre lines; touching spaces share a wall, and doorways cut openings in shared
walls. Extra partition walls and furniture complete the scene. Coordinates are metres in a
right-handed frame, x east, y north, z up; yaw is counter-clockwise from +x.

Example (``uav_lerobot/scenes/data/*.yaml`` hold the catalog)::

    name: example
    split: train                  # train | test | generated
    wall_thickness: 0.12
    ceiling_height: 2.6
    rooms:
      - {id: office, kind: room, rect: [0, 0, 6, 4]}          # [x0, y0, x1, y1]
      - {id: hall, kind: corridor, rect: [0, 4, 12, 6.5]}
    doors:
      - {id: d_office, rooms: [office, hall], center: [3, 4], width: 1.2}
    walls:                        # optional partitions, class "wall" unless given
      - {id: pillar_wall, from: [8, 0], to: [8, 2]}
    furniture:
      - {id: desk, room: office, rect: [0.5, 0.5, 2.1, 1.3], height: 0.75}
      - {id: shelf, room: office, rect: [5.4, 1, 5.9, 3], height: 2.0, class: unlabeled}
    evaluation_starts:            # test scenes: 15 positions x 4 yaws = 60 fixed starts
      positions: [[1, 2], [9, 5.2]]
      yaws_deg: [0, 90, 180, 270]

Parsing checks structure and types (:class:`FloorPlanError` names the file, the element and the
problem); :mod:`uav_lerobot.scenes.validation` checks geometry and topology.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

SPACE_KINDS = ("room", "corridor", "open")
SPLITS = ("train", "test", "generated", "dev")


class FloorPlanError(ValueError):
    """A floor-plan file is malformed or describes an impossible scene.

    The message reads ``"<source>: <element>: <problem>"``.
    """

    def __init__(self, source: str, element: str, problem: str) -> None:
        self.source = source
        self.element = element
        self.problem = problem
        super().__init__(f"{source}: {element}: {problem}")


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle ``[x0, x1] x [y0, y1]`` in metres (x0 < x1, y0 < y1)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        """Extent along x."""
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        """Extent along y."""
        return self.y1 - self.y0

    @property
    def center(self) -> tuple[float, float]:
        """Centre point ``(x, y)``."""
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether ``(x, y)`` lies inside the rectangle shrunk by ``margin`` on every side."""
        return (
            self.x0 + margin <= x <= self.x1 - margin and self.y0 + margin <= y <= self.y1 - margin
        )

    def overlap_area(self, other: Rect) -> float:
        """Area of the intersection with ``other`` (0 when they only touch)."""
        dx = min(self.x1, other.x1) - max(self.x0, other.x0)
        dy = min(self.y1, other.y1) - max(self.y0, other.y0)
        return max(dx, 0.0) * max(dy, 0.0)

    def as_list(self) -> list[float]:
        """``[x0, y0, x1, y1]``, the file representation."""
        return [self.x0, self.y0, self.x1, self.y1]


@dataclass(frozen=True)
class Space:
    """A room, corridor or open space: the free area bounded by wall centre lines ``rect``."""

    id: str
    kind: str
    rect: Rect


@dataclass(frozen=True)
class Door:
    """A doorway of clear ``width`` centred at ``center`` on the wall shared by ``rooms``."""

    id: str
    rooms: tuple[str, str]
    center: tuple[float, float]
    width: float


@dataclass(frozen=True)
class Wall:
    """An extra straight partition wall from ``start`` to ``end`` (centre line)."""

    id: str
    start: tuple[float, float]
    end: tuple[float, float]
    semantic: str = "wall"
    thickness: float | None = None  # None: the plan's wall thickness


@dataclass(frozen=True)
class Furniture:
    """A box of footprint ``rect`` standing on the floor of ``room``, ``height`` metres tall."""

    id: str
    room: str
    rect: Rect
    height: float
    semantic: str = "unlabeled"


@dataclass(frozen=True)
class EvaluationStarts:
    """Fixed evaluation starts: every position combined with every yaw."""

    positions: tuple[tuple[float, float], ...]
    yaws_deg: tuple[float, ...]

    def poses(self) -> list[tuple[float, float, float]]:
        """All starts as ``(x, y, yaw_rad)``, position-major (start index = pos * n_yaws + yaw)."""
        import math

        return [(x, y, math.radians(a)) for (x, y) in self.positions for a in self.yaws_deg]


@dataclass(frozen=True)
class FloorPlan:
    """A parsed office floor plan (see the module docstring for the file format)."""

    name: str
    split: str
    rooms: tuple[Space, ...]
    doors: tuple[Door, ...] = ()
    walls: tuple[Wall, ...] = ()
    furniture: tuple[Furniture, ...] = ()
    evaluation_starts: EvaluationStarts | None = None
    wall_thickness: float = 0.12
    ceiling_height: float = 2.6
    door_height: float = 2.1
    description: str = ""
    source: str = field(default="<memory>", compare=False)

    def space(self, space_id: str) -> Space:
        """The space with id ``space_id``; ``KeyError`` if absent."""
        for s in self.rooms:
            if s.id == space_id:
                return s
        raise KeyError(space_id)

    @property
    def bounds(self) -> Rect:
        """Bounding rectangle of all spaces, wall thickness included."""
        t = self.wall_thickness / 2
        return Rect(
            min(s.rect.x0 for s in self.rooms) - t,
            min(s.rect.y0 for s in self.rooms) - t,
            max(s.rect.x1 for s in self.rooms) + t,
            max(s.rect.y1 for s in self.rooms) + t,
        )

    def to_dict(self) -> dict[str, Any]:
        """The plan as plain data in the file format (the inverse of :func:`parse_floor_plan`)."""
        out: dict[str, Any] = {
            "name": self.name,
            "split": self.split,
            "description": self.description,
            "wall_thickness": self.wall_thickness,
            "ceiling_height": self.ceiling_height,
            "door_height": self.door_height,
            "rooms": [{"id": s.id, "kind": s.kind, "rect": s.rect.as_list()} for s in self.rooms],
            "doors": [
                {"id": d.id, "rooms": list(d.rooms), "center": list(d.center), "width": d.width}
                for d in self.doors
            ],
            "walls": [
                {
                    "id": w.id,
                    "from": list(w.start),
                    "to": list(w.end),
                    "class": w.semantic,
                    **({"thickness": w.thickness} if w.thickness is not None else {}),
                }
                for w in self.walls
            ],
            "furniture": [
                {
                    "id": f.id,
                    "room": f.room,
                    "rect": f.rect.as_list(),
                    "height": f.height,
                    "class": f.semantic,
                }
                for f in self.furniture
            ],
        }
        if self.evaluation_starts is not None:
            out["evaluation_starts"] = {
                "positions": [list(p) for p in self.evaluation_starts.positions],
                "yaws_deg": list(self.evaluation_starts.yaws_deg),
            }
        return out


class _Reader:
    """Typed access to YAML mappings that raises :class:`FloorPlanError` with context."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, element: str, problem: str) -> FloorPlanError:
        return FloorPlanError(self.source, element, problem)

    def mapping(self, value: Any, element: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(element, f"expected a mapping, got {type(value).__name__}")
        return value

    def field(self, m: dict[str, Any], key: str, element: str, default: Any = ...) -> Any:
        if key in m:
            return m[key]
        if default is ...:
            raise self.fail(element, f"missing required field '{key}'")
        return default

    def number(self, value: Any, element: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(element, f"expected a number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(element, f"must be > 0, got {value!r}")
        return float(value)

    def point(self, value: Any, element: str) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise self.fail(element, f"expected a point [x, y], got {value!r}")
        return (self.number(value[0], element), self.number(value[1], element))

    def rect(self, value: Any, element: str) -> Rect:
        if not isinstance(value, list | tuple) or len(value) != 4:
            raise self.fail(element, f"expected a rect [x0, y0, x1, y1], got {value!r}")
        x0, y0, x1, y1 = (self.number(v, element) for v in value)
        if not (x0 < x1 and y0 < y1):
            raise self.fail(element, f"rect {list(value)} must have x0 < x1 and y0 < y1")
        return Rect(x0, y0, x1, y1)

    def ident(self, m: dict[str, Any], element: str) -> str:
        value = self.field(m, "id", element)
        if not isinstance(value, str) or not value:
            raise self.fail(element, f"'id' must be a non-empty string, got {value!r}")
        return value

    def items(self, data: dict[str, Any], key: str, required: bool = False) -> list[Any]:
        value = data.get(key)
        if value is None:
            if required:
                raise self.fail(key, "missing required list")
            return []
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list, got {type(value).__name__}")
        return value


def parse_floor_plan(data: Any, source: str = "<memory>") -> FloorPlan:
    """Build a :class:`FloorPlan` from already-loaded YAML data, checking structure and types."""
    r = _Reader(source)
    top = r.mapping(data, "floor plan")
    known = {
        "name",
        "split",
        "description",
        "wall_thickness",
        "ceiling_height",
        "door_height",
        "rooms",
        "doors",
        "walls",
        "furniture",
        "evaluation_starts",
    }
    for key in top:
        if key not in known:
            raise r.fail(str(key), f"unknown top-level field (known: {', '.join(sorted(known))})")
    name = r.field(top, "name", "floor plan")
    if not isinstance(name, str) or not name:
        raise r.fail("name", f"must be a non-empty string, got {name!r}")
    split = r.field(top, "split", "floor plan", "train")
    if split not in SPLITS:
        raise r.fail("split", f"must be one of {SPLITS}, got {split!r}")

    rooms = []
    for i, item in enumerate(r.items(top, "rooms", required=True)):
        m = r.mapping(item, f"rooms[{i}]")
        ident = r.ident(m, f"rooms[{i}]")
        el = f"room '{ident}'"
        kind = r.field(m, "kind", el, "room")
        if kind not in SPACE_KINDS:
            raise r.fail(el, f"kind must be one of {SPACE_KINDS}, got {kind!r}")
        rooms.append(Space(ident, kind, r.rect(r.field(m, "rect", el), el)))

    doors = []
    for i, item in enumerate(r.items(top, "doors")):
        m = r.mapping(item, f"doors[{i}]")
        ident = r.ident(m, f"doors[{i}]")
        el = f"door '{ident}'"
        pair = r.field(m, "rooms", el)
        if (
            not isinstance(pair, list | tuple)
            or len(pair) != 2
            or not all(isinstance(p, str) for p in pair)
        ):
            raise r.fail(el, f"'rooms' must list the two room ids it connects, got {pair!r}")
        doors.append(
            Door(
                ident,
                (pair[0], pair[1]),
                r.point(r.field(m, "center", el), el),
                r.number(r.field(m, "width", el), el, positive=True),
            )
        )

    walls = []
    for i, item in enumerate(r.items(top, "walls")):
        m = r.mapping(item, f"walls[{i}]")
        ident = r.ident(m, f"walls[{i}]")
        el = f"wall '{ident}'"
        thickness = m.get("thickness")
        walls.append(
            Wall(
                ident,
                r.point(r.field(m, "from", el), el),
                r.point(r.field(m, "to", el), el),
                str(m.get("class", "wall")),
                None if thickness is None else r.number(thickness, el, positive=True),
            )
        )

    furniture = []
    for i, item in enumerate(r.items(top, "furniture")):
        m = r.mapping(item, f"furniture[{i}]")
        ident = r.ident(m, f"furniture[{i}]")
        el = f"furniture '{ident}'"
        room = r.field(m, "room", el)
        if not isinstance(room, str):
            raise r.fail(el, f"'room' must be a room id, got {room!r}")
        furniture.append(
            Furniture(
                ident,
                room,
                r.rect(r.field(m, "rect", el), el),
                r.number(r.field(m, "height", el), el, positive=True),
                str(m.get("class", "unlabeled")),
            )
        )

    starts = None
    if top.get("evaluation_starts") is not None:
        m = r.mapping(top["evaluation_starts"], "evaluation_starts")
        positions = r.field(m, "positions", "evaluation_starts")
        if not isinstance(positions, list) or not positions:
            raise r.fail("evaluation_starts", "'positions' must be a non-empty list of [x, y]")
        yaws = r.field(m, "yaws_deg", "evaluation_starts", [0, 90, 180, 270])
        if not isinstance(yaws, list) or not yaws:
            raise r.fail("evaluation_starts", "'yaws_deg' must be a non-empty list of angles")
        starts = EvaluationStarts(
            tuple(r.point(p, f"evaluation_starts.positions[{j}]") for j, p in enumerate(positions)),
            tuple(r.number(a, "evaluation_starts.yaws_deg") for a in yaws),
        )

    return FloorPlan(
        name=name,
        split=split,
        rooms=tuple(rooms),
        doors=tuple(doors),
        walls=tuple(walls),
        furniture=tuple(furniture),
        evaluation_starts=starts,
        wall_thickness=r.number(top.get("wall_thickness", 0.12), "wall_thickness", positive=True),
        ceiling_height=r.number(top.get("ceiling_height", 2.6), "ceiling_height", positive=True),
        door_height=r.number(top.get("door_height", 2.1), "door_height", positive=True),
        description=str(top.get("description", "")),
        source=source,
    )


def load_floor_plan(path: str | Path) -> FloorPlan:
    """Read, parse and validate a floor-plan YAML file; raise :class:`FloorPlanError` if bad."""
    from uav_lerobot.scenes.validation import validate_floor_plan

    path = Path(path)
    source = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError as exc:
        raise FloorPlanError(source, "file", "does not exist") from exc
    except yaml.YAMLError as exc:
        raise FloorPlanError(source, "file", f"is not valid YAML: {exc}") from exc
    plan = parse_floor_plan(data, source)
    validate_floor_plan(plan)
    return plan
