"""Families of seeded procedural floors (``gen:<family>:<seed>`` scenes) beyond the training
ranges, so policies see floors like the test floors' (0.9 m doorways, open spaces) in training.

- ``narrow``: the ``gen:<seed>`` office layout with 0.9-1.2 m doors.
- ``hall``: an open hall 10-20 m a side with a grid of pillars, rooms along one or two sides.
- ``warren``: rooms 2.5-4 m a side tiled edge to edge, doors (0.9-1.2 m) between neighbours.
- ``corridor``: a 15-30 m corridor 1.5-2.5 m wide, often with a leg (an L or a T), rooms along
  both.

Every family reuses the generator's building blocks (room tiling, doors, furnishing, the 15 x 4
evaluation starts) and its plans pass :func:`~uav_lerobot.scenes.validation.validate_floor_plan`.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uav_lerobot.scenes.generator import (
    OFFICE,
    DmRange,
    OfficeRanges,
    assemble_plan,
    check_seed,
    door,
    door_zones,
    metres,
    office_layout,
    tile,
    widest_door_dm,
)
from uav_lerobot.scenes.schema import Door, FloorPlan, Furniture, Rect, Space

#: Door widths of the families that reach the test floors' 0.9 m doorways.
NARROW_DOOR_DM: DmRange = (9, 12)
#: Door widths of the families that span the test and the training doorways.
ANY_DOOR_DM: DmRange = (9, 20)
NARROW = dataclasses.replace(OFFICE, door_width_dm=NARROW_DOOR_DM)
CORRIDOR = OfficeRanges(
    corridor_width_dm=(15, 25),
    spine_length_dm=(150, 300),
    leg_length_dm=(100, 300),
    door_width_dm=ANY_DOOR_DM,
    leg_probability=0.7,
    tee_probability=0.5,
)
HALL_SIDE_DM: DmRange = (100, 200)
HALL_ROOM_SIDE_DM: DmRange = (30, 60)
HALL_EAST_ROOMS_PROBABILITY = 0.5
PILLAR_PITCH = (3.5, 5.0)  # m between pillar centres
PILLAR_SIDE = (0.3, 0.5)  # m, square
PILLAR_WALL_MARGIN = 2.2  # m from a pillar centre to the hall's walls
PILLAR_SKIP_PROBABILITY = 0.15
WARREN_SIDE_DM: DmRange = (80, 160)
WARREN_ROOM_SIDE_DM: DmRange = (25, 40)
WARREN_EXTRA_DOOR_PROBABILITY = 0.25
_WARREN_TRIES = 100

#: What a layout draws: spaces, doors and fixed furniture (pillars).
Parts = tuple[list[Space], list[Door], tuple[Furniture, ...]]
#: A family's layout, drawn from a random generator.
Layout = Callable[[np.random.Generator], Parts]


@dataclass(frozen=True)
class Family:
    """A floor family: its layout, the phrase that opens its plans' descriptions and the range
    its door widths are drawn from (dm)."""

    layout: Layout
    title: str
    door_width_dm: DmRange


def _office_family(ranges: OfficeRanges) -> Layout:
    def layout(rng: np.random.Generator) -> Parts:
        spaces, doors = office_layout(rng, ranges)
        return spaces, doors, ()

    return layout


def _hall_layout(rng: np.random.Generator) -> Parts:
    """An open hall with rooms along its north side (and sometimes its east side), pillars."""
    m = metres
    width = int(rng.integers(HALL_SIDE_DM[0], HALL_SIDE_DM[1] + 1))
    height = int(rng.integers(HALL_SIDE_DM[0], HALL_SIDE_DM[1] + 1))
    hall = Space("hall", "open", Rect(0.0, 0.0, m(width), m(height)))
    spaces, doors = [hall], []
    sides = [("n", width)]
    if rng.random() < HALL_EAST_ROOMS_PROBABILITY:
        sides.append(("e", height))
    for label, total in sides:
        at = 0
        for k, w in enumerate(tile(rng, total, HALL_ROOM_SIDE_DM)):
            d = int(rng.integers(HALL_ROOM_SIDE_DM[0], HALL_ROOM_SIDE_DM[1] + 1))
            if label == "n":
                rect = Rect(m(at), m(height), m(at + w), m(height + d))
                axis, line = "x", m(height)
            else:
                rect = Rect(m(width), m(at), m(width + d), m(at + w))
                axis, line = "y", m(width)
            room = Space(f"room_{label}{k + 1}", "room", rect)
            spaces.append(room)
            doors.append(
                door(
                    rng, f"d_{room.id}", room.id, hall.id, axis, line, m(at), m(at + w), ANY_DOOR_DM
                )
            )
            at += w
    return spaces, doors, _pillars(rng, spaces, doors, hall)


def _pillars(
    rng: np.random.Generator, spaces: list[Space], doors: list[Door], hall: Space
) -> tuple[Furniture, ...]:
    """A regular grid of floor-to-ceiling pillars (class wall) in ``hall``, none in front of a
    door and a few left out at random."""
    plan = FloorPlan(name="hall", split="generated", rooms=tuple(spaces), doors=tuple(doors))
    zones = door_zones(plan, hall)
    pitch = round(float(rng.uniform(*PILLAR_PITCH)), 1)
    half = round(float(rng.uniform(*PILLAR_SIDE)), 2) / 2
    r = hall.rect

    def centres(lo: float, hi: float) -> np.ndarray:
        n = int((hi - lo - 2 * PILLAR_WALL_MARGIN) // pitch) + 1
        first = (lo + hi - (n - 1) * pitch) / 2
        return np.round(first + pitch * np.arange(n), 2)

    out = []
    for x in centres(r.x0, r.x1):
        for y in centres(r.y0, r.y1):
            rect = Rect(
                round(x - half, 2), round(y - half, 2), round(x + half, 2), round(y + half, 2)
            )
            if rng.random() < PILLAR_SKIP_PROBABILITY:
                continue
            if any(z.overlap_area(rect) > 0 for z in zones):
                continue
            out.append(
                Furniture(f"hall_pillar{len(out) + 1}", hall.id, rect, plan.ceiling_height, "wall")
            )
    return tuple(out)


def _warren_layout(rng: np.random.Generator) -> Parts:
    """Columns of small rooms, each column tiled into rows of its own, joined by a random
    spanning tree of doors between neighbours plus a few extra doors (tried again on the rare
    draw where two columns share no wall long enough for a door)."""
    for _ in range(_WARREN_TRIES):
        layout = _warren_attempt(rng)
        if layout is not None:
            return layout
    raise RuntimeError(f"no connected warren in {_WARREN_TRIES} tries")


def _warren_attempt(rng: np.random.Generator) -> Parts | None:
    width = int(rng.integers(WARREN_SIDE_DM[0], WARREN_SIDE_DM[1] + 1))
    height = int(rng.integers(WARREN_SIDE_DM[0], WARREN_SIDE_DM[1] + 1))
    cells: list[tuple[int, int, int, int]] = []  # x0, y0, x1, y1 in dm
    x = 0
    for w in tile(rng, width, WARREN_ROOM_SIDE_DM):
        y = 0
        for h in tile(rng, height, WARREN_ROOM_SIDE_DM):
            cells.append((x, y, x + w, y + h))
            y += h
        x += w
    walls = _shared_walls(cells)
    order = rng.permutation(len(walls))
    parent = list(range(len(cells)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    chosen = []
    for k in order:
        a, b = walls[k][0], walls[k][1]
        if root(a) != root(b):
            parent[root(a)] = root(b)
            chosen.append(k)
        elif rng.random() < WARREN_EXTRA_DOOR_PROBABILITY:
            chosen.append(k)
    if len({root(i) for i in range(len(cells))}) > 1:
        return None
    m = metres
    spaces = [
        Space(f"room_{i + 1}", "room", Rect(m(x0), m(y0), m(x1), m(y1)))
        for i, (x0, y0, x1, y1) in enumerate(cells)
    ]
    doors = []
    for k in sorted(chosen):
        a, b, axis, line, lo, hi = walls[k]
        widths = (NARROW_DOOR_DM[0], min(NARROW_DOOR_DM[1], widest_door_dm(m(hi - lo))))
        ident = f"d_{spaces[a].id}_{spaces[b].id}"
        doors.append(
            door(rng, ident, spaces[a].id, spaces[b].id, axis, m(line), m(lo), m(hi), widths)
        )
    return spaces, doors, ()


def _shared_walls(
    cells: list[tuple[int, int, int, int]],
) -> list[tuple[int, int, str, int, int, int]]:
    """Every wall shared by two cells long enough for the narrowest door:
    ``(a, b, axis, line, lo, hi)`` with ``axis`` the wall's direction, in decimetres."""
    out = []
    for a, (ax0, ay0, ax1, ay1) in enumerate(cells):
        for b in range(a + 1, len(cells)):
            bx0, by0, bx1, by1 = cells[b]
            if ax1 == bx0 or bx1 == ax0:
                line, lo, hi, axis = (ax1 if ax1 == bx0 else ax0), max(ay0, by0), min(ay1, by1), "y"
            elif ay1 == by0 or by1 == ay0:
                line, lo, hi, axis = (ay1 if ay1 == by0 else ay0), max(ax0, bx0), min(ax1, bx1), "x"
            else:
                continue
            if hi > lo and widest_door_dm(metres(hi - lo)) >= NARROW_DOOR_DM[0]:
                out.append((a, b, axis, line, lo, hi))
    return out


FAMILIES: dict[str, Family] = {
    "narrow": Family(_office_family(NARROW), "Procedural narrow-door office floor", NARROW_DOOR_DM),
    "hall": Family(_hall_layout, "Procedural pillared hall", ANY_DOOR_DM),
    "warren": Family(_warren_layout, "Procedural warren of small rooms", NARROW_DOOR_DM),
    "corridor": Family(_office_family(CORRIDOR), "Procedural long-corridor floor", ANY_DOOR_DM),
}


def generate_family_floor_plan(family: str, seed: int) -> FloorPlan:
    """A valid procedural floor of ``family`` (one of :data:`FAMILIES`) named
    ``gen:<family>:<seed>`` (split ``generated``); the same seed always gives the same plan.

    Raises ``ValueError`` naming the families for an unknown family, and for a seed that is not
    a non-negative integer.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown floor family '{family}' (families: {', '.join(FAMILIES)})")
    check_seed(seed)
    # The family's name joins the seed, so gen:<family>:<seed> shares no draws with gen:<seed>.
    rng = np.random.default_rng([seed, zlib.crc32(family.encode())])
    spaces, doors, fixtures = FAMILIES[family].layout(rng)
    title = f"{FAMILIES[family].title} (seed {seed})"
    return assemble_plan(f"gen:{family}:{seed}", title, rng, spaces, doors, fixtures)
