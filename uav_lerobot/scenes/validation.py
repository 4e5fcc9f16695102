"""Geometric and topological validation of floor plans.

:func:`validate_floor_plan` runs after parsing (``schema.load_floor_plan`` calls it) and raises
:class:`~uav_lerobot.scenes.schema.FloorPlanError` ``"<file>: <element>: <problem>"`` on the
first problem found: ids, heights, spaces, doors, connectivity, partitions, furniture, then the
evaluation starts (whose clearance check needs the derived geometry of a sound plan).
"""

from __future__ import annotations

from collections import defaultdict

from uav_lerobot.scenes.geometry import (
    door_cut_halfwidth,
    door_placement,
    shared_edge_interval,
)
from uav_lerobot.scenes.schema import FloorPlan, FloorPlanError, Rect
from uav_lerobot.scenes.semantics import LABELLABLE_CLASSES
from uav_lerobot.scenes.spawns import nearest_obstacle, required_distance
from uav_lerobot.sim.spec import DEFAULT_DRONE

#: Free margin (m) the drone needs on each side when passing a doorway.
DOOR_MARGIN = 0.1
#: Narrowest doorway (clear width, m) and narrowest space interior the drone can use.
MIN_PASSAGE = DEFAULT_DRONE.size[1] + 2 * DOOR_MARGIN
#: Furniture must stay this far (m) from a door opening, measured from the wall face.
DOORWAY_KEEPOUT = 0.6
#: The ceiling (and door head) must be this far (m) above the flight height.
HEADROOM = 0.5
#: Test scenes carry exactly this many start positions and yaws (15 x 4 = 60 episodes).
TEST_START_POSITIONS = 15
TEST_START_YAWS = 4
_EPS = 1e-6


def validate_floor_plan(plan: FloorPlan) -> None:
    """Raise :class:`~uav_lerobot.scenes.schema.FloorPlanError` if ``plan`` is not a valid scene."""
    _check_ids(plan)
    _check_heights(plan)
    _check_spaces(plan)
    _check_doors(plan)
    _check_connectivity(plan)
    _check_walls(plan)
    _check_furniture(plan)
    _check_starts(plan)


def _fail(plan: FloorPlan, element: str, problem: str) -> FloorPlanError:
    return FloorPlanError(plan.source, element, problem)


def _check_ids(plan: FloorPlan) -> None:
    seen: dict[str, str] = {}
    elements = (
        [("room", s.id) for s in plan.rooms]
        + [("door", d.id) for d in plan.doors]
        + [("wall", w.id) for w in plan.walls]
        + [("furniture", f.id) for f in plan.furniture]
    )
    for kind, ident in elements:
        if ident in seen:
            raise _fail(
                plan, f"{kind} '{ident}'", f"duplicate id (already used by a {seen[ident]})"
            )
        seen[ident] = kind


def _check_heights(plan: FloorPlan) -> None:
    min_height = DEFAULT_DRONE.flight_height + HEADROOM
    if plan.ceiling_height < plan.door_height:
        raise _fail(
            plan,
            "ceiling_height",
            f"{plan.ceiling_height:g} m is lower than door_height {plan.door_height:g} m",
        )
    for key, value in (("ceiling_height", plan.ceiling_height), ("door_height", plan.door_height)):
        if value < min_height - _EPS:
            raise _fail(
                plan,
                key,
                f"{value:g} m leaves too little headroom: needs >= {min_height:g} m "
                f"(flight height {DEFAULT_DRONE.flight_height:g} m + {HEADROOM:g} m)",
            )


def _interior(plan: FloorPlan, rect: Rect) -> Rect | None:
    t = plan.wall_thickness / 2
    if rect.width <= 2 * t or rect.height <= 2 * t:
        return None
    return Rect(rect.x0 + t, rect.y0 + t, rect.x1 - t, rect.y1 - t)


def _check_spaces(plan: FloorPlan) -> None:
    if not plan.rooms:
        raise _fail(plan, "rooms", "a floor plan needs at least one space")
    for s in plan.rooms:
        w, h = s.rect.width - plan.wall_thickness, s.rect.height - plan.wall_thickness
        if min(w, h) < MIN_PASSAGE - _EPS:
            raise _fail(
                plan,
                f"room '{s.id}'",
                f"interior {w:.2f} x {h:.2f} m is too small for the drone "
                f"(needs >= {MIN_PASSAGE:.2f} m each way)",
            )
    for i, a in enumerate(plan.rooms):
        for b in plan.rooms[i + 1 :]:
            area = a.rect.overlap_area(b.rect)
            if area > _EPS:
                raise _fail(plan, f"room '{b.id}'", f"overlaps room '{a.id}' ({area:.2f} m2)")


def _check_doors(plan: FloorPlan) -> None:
    ids = {s.id for s in plan.rooms}
    half_t = plan.wall_thickness / 2
    by_wall: dict[tuple[str, float], list[tuple[float, float, str]]] = defaultdict(list)
    for d in plan.doors:
        el = f"door '{d.id}'"
        a, b = d.rooms
        if a == b:
            raise _fail(plan, el, f"connects room '{a}' to itself")
        for r in d.rooms:
            if r not in ids:
                raise _fail(plan, el, f"references unknown room '{r}' (known: {sorted(ids)})")
        if d.width < MIN_PASSAGE - _EPS:
            raise _fail(
                plan,
                el,
                f"clear width {d.width:g} m is too narrow for the drone: needs >= "
                f"{MIN_PASSAGE:.2f} m ({DEFAULT_DRONE.size[1]:g} m + 2 x {DOOR_MARGIN:g} m)",
            )
        place = door_placement(plan, d)
        interval = shared_edge_interval(plan, d)
        if place is None or interval is None:
            raise _fail(
                plan, el, f"centre {list(d.center)} is not on a wall shared by '{a}' and '{b}'"
            )
        half = door_cut_halfwidth(d)
        lo, hi = interval[0] + half_t, interval[1] - half_t
        cut = (place.along - half, place.along + half)
        if cut[0] < lo - _EPS or cut[1] > hi + _EPS:
            raise _fail(
                plan,
                el,
                f"opening plus jambs [{cut[0]:.2f}, {cut[1]:.2f}] does not fit the wall shared "
                f"by '{a}' and '{b}' ([{lo:.2f}, {hi:.2f}] clear of the corner walls)",
            )
        by_wall[(place.axis, round(place.line, 6))].append((cut[0], cut[1], d.id))
    for cuts in by_wall.values():
        cuts.sort()
        for (_, hi0, id0), (lo1, _, id1) in zip(cuts, cuts[1:], strict=False):
            if lo1 < hi0 - _EPS:
                raise _fail(plan, f"door '{id1}'", f"overlaps door '{id0}' on the same wall")


def _check_connectivity(plan: FloorPlan) -> None:
    neighbours: dict[str, set[str]] = defaultdict(set)
    for d in plan.doors:
        a, b = d.rooms
        neighbours[a].add(b)
        neighbours[b].add(a)
    first = plan.rooms[0].id
    reached, frontier = {first}, [first]
    while frontier:
        for n in neighbours[frontier.pop()] - reached:
            reached.add(n)
            frontier.append(n)
    for s in plan.rooms:
        if s.id not in reached:
            raise _fail(plan, f"room '{s.id}'", f"unreachable from '{first}' through doors")


def _check_walls(plan: FloorPlan) -> None:
    bounds = plan.bounds
    for w in plan.walls:
        el = f"wall '{w.id}'"
        if w.semantic not in LABELLABLE_CLASSES:
            raise _fail(plan, el, f"unknown class '{w.semantic}' (one of {LABELLABLE_CLASSES})")
        if w.start == w.end:
            raise _fail(plan, el, "has zero length")
        for p in (w.start, w.end):
            if not bounds.contains(*p, margin=-_EPS):
                raise _fail(
                    plan, el, f"end {list(p)} lies outside the floor bounds {bounds.as_list()}"
                )


def _door_keepout(plan: FloorPlan, room_id: str) -> list[tuple[str, Rect]]:
    """The zones in front of each door opening of ``room_id``, on that room's side."""
    zones = []
    for d in plan.doors:
        if room_id not in d.rooms:
            continue
        place = door_placement(plan, d)
        if place is None:
            continue
        rect = plan.space(room_id).rect
        depth = plan.wall_thickness / 2 + DOORWAY_KEEPOUT
        lo, hi = place.along - d.width / 2, place.along + d.width / 2
        if place.axis == "x":
            side = 1.0 if rect.center[1] > place.line else -1.0
            y0, y1 = sorted((place.line, place.line + side * depth))
            zones.append((d.id, Rect(lo, y0, hi, y1)))
        else:
            side = 1.0 if rect.center[0] > place.line else -1.0
            x0, x1 = sorted((place.line, place.line + side * depth))
            zones.append((d.id, Rect(x0, lo, x1, hi)))
    return zones


def _check_furniture(plan: FloorPlan) -> None:
    ids = {s.id for s in plan.rooms}
    for f in plan.furniture:
        el = f"furniture '{f.id}'"
        if f.semantic not in LABELLABLE_CLASSES:
            raise _fail(plan, el, f"unknown class '{f.semantic}' (one of {LABELLABLE_CLASSES})")
        if f.room not in ids:
            raise _fail(plan, el, f"references unknown room '{f.room}' (known: {sorted(ids)})")
        interior = _interior(plan, plan.space(f.room).rect)
        r = f.rect
        if interior is None or not (
            interior.contains(r.x0, r.y0, margin=-_EPS) and interior.contains(r.x1, r.y1, -_EPS)
        ):
            raise _fail(
                plan,
                el,
                f"footprint {r.as_list()} is not inside the interior of room '{f.room}' "
                f"({interior.as_list() if interior else 'none'})",
            )
        for door_id, zone in _door_keepout(plan, f.room):
            if zone.overlap_area(r) > _EPS:
                raise _fail(
                    plan,
                    el,
                    f"blocks doorway '{door_id}': furniture must stay >= {DOORWAY_KEEPOUT:g} m "
                    "from the opening",
                )


def _check_starts(plan: FloorPlan) -> None:
    starts = plan.evaluation_starts
    if plan.split == "test":
        if starts is None:
            raise _fail(plan, "evaluation_starts", "a test scene needs evaluation starts")
        if (
            len(starts.positions) != TEST_START_POSITIONS
            or len(set(starts.yaws_deg)) != len(starts.yaws_deg)
            or len(starts.yaws_deg) != TEST_START_YAWS
        ):
            raise _fail(
                plan,
                "evaluation_starts",
                f"a test scene needs exactly {TEST_START_POSITIONS} positions x "
                f"{TEST_START_YAWS} distinct yaws, got {len(starts.positions)} x "
                f"{list(starts.yaws_deg)}",
            )
    if starts is None:
        return
    need = required_distance()
    seen: set[tuple[float, float]] = set()
    for j, (x, y) in enumerate(starts.positions):
        el = f"evaluation_starts.positions[{j}]"
        if (x, y) in seen:
            raise _fail(plan, el, f"({x:g}, {y:g}) is listed twice")
        seen.add((x, y))
        if not any(s.rect.contains(x, y) for s in plan.rooms):
            raise _fail(plan, el, f"({x:g}, {y:g}) is outside every space")
        dist, name = nearest_obstacle(plan, x, y)
        if dist < need - _EPS:
            raise _fail(
                plan,
                el,
                f"({x:g}, {y:g}) is {max(dist, 0.0):.2f} m from '{name}': too close, the drone "
                f"needs >= {need:.2f} m (circumradius + clearance)",
            )
