"""Seeded procedural office floors (``gen:<seed>`` scenes) in the training scenes' ranges.

Layout: a corridor spine (2-3 m wide, 6-15 m long) along x with rooms tiled along both sides,
and optionally a second corridor segment at the spine's east end (an L) with rooms tiled along
its east side. Rooms are 3-9 m on each side and at least 3 x 6 m in area; each has a 1-2 m door
to its corridor, some neighbours get a door between them. Desks, tables and tall shelves stand
in the rooms, away from doorways, always leaving room to spawn. Fifteen evaluation positions
(x 4 yaws) are spread over the rooms, so generated floors can be evaluated like test floors.

Lengths are drawn as integer decimetres, so shared walls line up exactly. The building blocks
(room tiling, doors, furnishing, evaluation starts, :func:`assemble_plan`) and
:class:`OfficeRanges` also serve the other floor families (:mod:`uav_lerobot.scenes.families`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from uav_lerobot.scenes.geometry import JAMB_PROUD, JAMB_WIDTH
from uav_lerobot.scenes.schema import (
    Door,
    EvaluationStarts,
    FloorPlan,
    Furniture,
    Rect,
    Space,
)
from uav_lerobot.scenes.spawns import (
    SPAWN_CLEARANCE,
    required_distance,
    spawn_area,
    spawn_clearance_mask,
    spawn_spaces,
)
from uav_lerobot.scenes.validation import DOORWAY_KEEPOUT, validate_floor_plan

WALL_THICKNESS = 0.12
_DM = 10  # decimetres per metre
_FURNITURE_GAP = 0.3  # m between furniture pieces
_DOOR_EXTRA_KEEPOUT = 0.2  # m beyond the validation keep-out, also along the wall
_MIN_SPAWN_CELLS = 100  # 0.1 m cells of guaranteed spawn area left in each room
_START_GRID = 0.25  # m
_START_MARGIN = 0.03  # m of extra clearance for evaluation starts
N_START_POSITIONS = 15
START_YAWS_DEG = (0.0, 90.0, 180.0, 270.0)
#: A furniture kind: (name, length range, depth range, height range), metres.
_Piece = tuple[str, tuple[float, float], tuple[float, float], tuple[float, float]]
#: An inclusive integer range of decimetres.
DmRange = tuple[int, int]


@dataclass(frozen=True)
class OfficeRanges:
    """The ranges of a corridor-and-rooms layout (:func:`office_layout`), in decimetres."""

    #: Width of each corridor segment.
    corridor_width_dm: DmRange = (20, 30)
    #: Length of the spine (the corridor along x).
    spine_length_dm: DmRange = (60, 150)
    #: A leg's shortest length beyond the spine's width, and its longest total length.
    leg_length_dm: DmRange = (30, 150)
    #: Clear width of every door.
    door_width_dm: DmRange = (10, 20)
    #: Side of a room along its corridor (and the shortest side across).
    room_side_dm: DmRange = (30, 90)
    #: Longest side of a room across its corridor.
    room_depth_max_dm: int = 80
    #: Smallest room area (dm2).
    room_min_area_dm2: int = 1800
    #: Chance of a door between neighbouring rooms on one side of the spine.
    neighbour_door_probability: float = 0.35
    #: Chance of a leg at the spine's east end (an L).
    leg_probability: float = 0.5
    #: Chance that a leg also runs past the spine on the other side (a T).
    tee_probability: float = 0.0


#: The thesis's training ranges: the ``gen:<seed>`` floors.
OFFICE = OfficeRanges()


def generate_floor_plan(seed: int) -> FloorPlan:
    """A valid procedural office floor named ``gen:<seed>`` (split ``generated``).

    The same seed always gives the same plan; ``seed`` must be a non-negative integer.
    """
    check_seed(seed)
    rng = np.random.default_rng(seed)
    spaces, doors = office_layout(rng, OFFICE)
    return assemble_plan(
        f"gen:{seed}", f"Procedural office floor (seed {seed})", rng, spaces, doors
    )


def check_seed(seed: object) -> None:
    """Raise ``ValueError`` unless ``seed`` is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"generator seed must be a non-negative integer, got {seed!r}")


def assemble_plan(
    name: str,
    title: str,
    rng: np.random.Generator,
    spaces: list[Space],
    doors: list[Door],
    fixtures: tuple[Furniture, ...] = (),
) -> FloorPlan:
    """The validated plan ``name`` of ``spaces`` and ``doors``: ``fixtures`` (e.g. pillars)
    first, then furniture drawn from ``rng`` around them, then the evaluation starts; the
    description begins with ``title``."""
    plan = FloorPlan(
        name=name,
        split="generated",
        rooms=tuple(spaces),
        doors=tuple(doors),
        wall_thickness=WALL_THICKNESS,
        source=name,
    )
    plan = dataclasses.replace(plan, furniture=(*fixtures, *furnish(plan, rng, fixtures)))
    starts = EvaluationStarts(tuple(start_positions(plan)), START_YAWS_DEG)
    n_rooms = len(spawn_spaces(plan))
    area = sum(s.rect.width * s.rect.height for s in plan.rooms)
    plan = dataclasses.replace(
        plan,
        evaluation_starts=starts,
        description=(
            f"{title}: {len(plan.rooms) - n_rooms} corridor segment(s), {n_rooms} rooms, "
            f"{area:.0f} m2."
        ),
    )
    validate_floor_plan(plan)
    return plan


def metres(dm: int) -> float:
    """``dm`` decimetres in metres."""
    return dm / _DM


def tile(rng: np.random.Generator, total: int, side_dm: DmRange = OFFICE.room_side_dm) -> list[int]:
    """Split ``total`` decimetres into room widths within ``side_dm``."""
    lo, hi = side_dm
    k = int(rng.integers(math.ceil(total / hi), total // lo + 1))
    widths, left = [], total
    for i in range(k - 1):
        rest = k - i - 1
        w = int(rng.integers(max(lo, left - hi * rest), min(hi, left - lo * rest) + 1))
        widths.append(w)
        left -= w
    return [*widths, left]


def _depth(rng: np.random.Generator, width: int, ranges: OfficeRanges) -> int:
    low = max(ranges.room_side_dm[0], math.ceil(ranges.room_min_area_dm2 / width))
    return int(rng.integers(low, ranges.room_depth_max_dm + 1))


def widest_door_dm(wall_length: float) -> int:
    """The widest door (dm, with a decimetre to spare) that fits a shared wall of
    ``wall_length`` metres between its corner walls and with both jambs."""
    return int((wall_length - WALL_THICKNESS - 2 * JAMB_WIDTH) * _DM) - 1


def door(
    rng: np.random.Generator,
    ident: str,
    a: str,
    b: str,
    axis: str,
    line: float,
    lo: float,
    hi: float,
    width_dm: DmRange = OFFICE.door_width_dm,
) -> Door:
    """A door of random width in ``width_dm`` on wall ``line`` (along ``axis``) within the
    shared interval ``[lo, hi]``, which must be long enough for the widest."""
    width = metres(int(rng.integers(width_dm[0], width_dm[1] + 1)))
    slack = WALL_THICKNESS / 2 + width / 2 + JAMB_WIDTH + 0.01
    along = round(float(rng.uniform(lo + slack, hi - slack)), 2)
    center = (along, line) if axis == "x" else (line, along)
    return Door(ident, (a, b), center, width)


def office_layout(rng: np.random.Generator, ranges: OfficeRanges) -> tuple[list[Space], list[Door]]:
    """Corridor spine with rooms both sides, optionally a leg (an L or a T) with rooms on its
    east side."""
    m = metres
    cw = int(rng.integers(ranges.corridor_width_dm[0], ranges.corridor_width_dm[1] + 1))
    length = int(rng.integers(ranges.spine_length_dm[0], ranges.spine_length_dm[1] + 1))
    spaces = [Space("corridor", "corridor", Rect(0.0, 0.0, m(length), m(cw)))]
    doors: list[Door] = []
    widths = ranges.door_width_dm
    for side, label in ((1, "n"), (-1, "s")):
        x, previous = 0, None
        for k, w in enumerate(tile(rng, length, ranges.room_side_dm)):
            d = _depth(rng, w, ranges)
            y0, y1 = (cw, cw + d) if side > 0 else (-d, 0)
            room = Space(f"office_{label}{k + 1}", "room", Rect(m(x), m(y0), m(x + w), m(y1)))
            spaces.append(room)
            line = m(cw) if side > 0 else 0.0
            doors.append(
                door(rng, f"d_{room.id}", room.id, "corridor", "x", line, m(x), m(x + w), widths)
            )
            if previous is not None and rng.random() < ranges.neighbour_door_probability:
                pr = previous.rect
                lo, hi = (
                    (m(cw), min(pr.y1, room.rect.y1))
                    if side > 0
                    else (max(pr.y0, room.rect.y0), 0.0)
                )
                ident = f"d_{previous.id}_{room.id}"
                doors.append(door(rng, ident, previous.id, room.id, "y", m(x), lo, hi, widths))
            previous = room
            x += w
    if rng.random() < ranges.leg_probability:
        spaces, doors = _add_leg(rng, spaces, doors, length, cw, ranges)
    return spaces, doors


def _add_leg(
    rng: np.random.Generator,
    spaces: list[Space],
    doors: list[Door],
    x_dm: int,
    cw: int,
    ranges: OfficeRanges,
) -> tuple[list[Space], list[Door]]:
    """A second corridor segment at the spine's east end, running north or south (or, a T,
    both), with rooms along its east side."""
    m = metres
    lw = int(rng.integers(ranges.corridor_width_dm[0], ranges.corridor_width_dm[1] + 1))
    longest = ranges.leg_length_dm[1]
    extra = int(rng.integers(ranges.leg_length_dm[0], longest - cw + 1))
    north = rng.random() < 0.5
    y0, y1 = (0, cw + extra) if north else (-extra, cw)
    shortest = ranges.room_side_dm[0]
    tee_fits = longest - cw - extra >= shortest
    if ranges.tee_probability and tee_fits and rng.random() < ranges.tee_probability:
        other = int(rng.integers(shortest, longest - cw - extra + 1))
        y0, y1 = (-other, y1) if north else (y0, cw + other)
    leg = Space("corridor_east", "corridor", Rect(m(x_dm), m(y0), m(x_dm + lw), m(y1)))
    # The spine's end wall is only `cw` long: leave room for the corner walls and jambs.
    end_widths = (ranges.door_width_dm[0], min(ranges.door_width_dm[1], widest_door_dm(m(cw))))
    doors = [
        *doors,
        door(rng, "d_corridor_east", "corridor", leg.id, "y", m(x_dm), 0.0, m(cw), end_widths),
    ]
    spaces = [*spaces, leg]
    y = y0
    for k, w in enumerate(tile(rng, y1 - y0, ranges.room_side_dm)):
        d = _depth(rng, w, ranges)
        room = Space(
            f"office_e{k + 1}", "room", Rect(m(x_dm + lw), m(y), m(x_dm + lw + d), m(y + w))
        )
        spaces.append(room)
        doors.append(
            door(
                rng,
                f"d_{room.id}",
                room.id,
                leg.id,
                "y",
                m(x_dm + lw),
                m(y),
                m(y + w),
                ranges.door_width_dm,
            )
        )
        y += w
    return spaces, doors


def door_zones(plan: FloorPlan, room: Space) -> list[Rect]:
    """Generous keep-out rectangles in front of every door of ``room``."""
    zones = []
    reach = WALL_THICKNESS / 2 + DOORWAY_KEEPOUT + _DOOR_EXTRA_KEEPOUT
    for d in plan.doors:
        if room.id not in d.rooms:
            continue
        cx, cy = d.center
        half = d.width / 2 + JAMB_WIDTH + _DOOR_EXTRA_KEEPOUT
        if abs(cy - room.rect.y0) < 1e-6 or abs(cy - room.rect.y1) < 1e-6:
            zones.append(Rect(cx - half, cy - reach, cx + half, cy + reach))
        else:
            zones.append(Rect(cx - reach, cy - half, cx + reach, cy + half))
    return zones


def _spawn_area_left(interior: Rect, rects: list[Rect]) -> bool:
    """Whether a conservative spawn area (walls, jambs and ``rects``) remains in ``interior``."""
    need = required_distance() + JAMB_PROUD
    xs = np.arange(interior.x0 + need, interior.x1 - need + 1e-9, 0.1)
    ys = np.arange(interior.y0 + need, interior.y1 - need + 1e-9, 0.1)
    if not xs.size or not ys.size:
        return False
    gx, gy = np.meshgrid(xs, ys)
    ok = np.ones_like(gx, dtype=bool)
    for r in rects:
        dx = np.maximum(np.maximum(r.x0 - gx, gx - r.x1), 0.0)
        dy = np.maximum(np.maximum(r.y0 - gy, gy - r.y1), 0.0)
        ok &= np.hypot(dx, dy) >= required_distance()
    return int(ok.sum()) >= _MIN_SPAWN_CELLS


def _furniture_kinds(area: float) -> list[_Piece]:
    """Candidate pieces: (kind, length range, depth range, height range) in metres."""
    kinds = [
        ("desk", (1.2, 1.8), (0.7, 0.8), (0.75, 0.75)),
        ("desk", (1.2, 1.8), (0.7, 0.8), (0.75, 0.75)),
        ("shelf", (0.8, 2.0), (0.35, 0.5), (1.8, 2.0)),
        ("cabinet", (0.8, 1.2), (0.5, 0.6), (0.8, 1.1)),
    ]
    if area >= 30:
        kinds.append(("shelf", (0.8, 2.0), (0.35, 0.5), (1.8, 2.0)))
    return kinds


def furnish(
    plan: FloorPlan, rng: np.random.Generator, fixtures: tuple[Furniture, ...] = ()
) -> list[Furniture]:
    """Wall-hugging desks, shelves and cabinets (plus a meeting table in large rooms) in every
    room and open space, kept clear of doorways and of ``fixtures`` already standing there."""
    out: list[Furniture] = []
    half_t = WALL_THICKNESS / 2
    for room in spawn_spaces(plan):
        r = room.rect
        interior = Rect(r.x0 + half_t, r.y0 + half_t, r.x1 - half_t, r.y1 - half_t)
        zones = door_zones(plan, room)
        placed = [f.rect for f in fixtures if f.room == room.id]
        kinds = _furniture_kinds(r.width * r.height)
        order = rng.permutation(len(kinds))[: int(rng.integers(2, len(kinds) + 1))]
        pieces = [kinds[i] for i in order]
        if r.width * r.height >= 36 and rng.random() < 0.6:
            pieces.insert(0, ("table", (1.8, 2.6), (0.9, 1.2), (0.75, 0.75)))
        for kind, length_r, depth_r, height_r in pieces:
            for _ in range(20):
                rect = _propose(rng, kind, interior, length_r, depth_r)
                if rect is None or any(z.overlap_area(rect) > 0 for z in zones):
                    continue
                if any(_gap(rect, p) < _FURNITURE_GAP for p in placed):
                    continue
                if not _spawn_area_left(interior, [*placed, rect]):
                    continue
                placed.append(rect)
                height = round(float(rng.uniform(*height_r)), 2)
                out.append(Furniture(f"{room.id}_{kind}{len(placed)}", room.id, rect, height))
                break
    return out


def _propose(
    rng: np.random.Generator,
    kind: str,
    interior: Rect,
    length_r: tuple[float, float],
    depth_r: tuple[float, float],
) -> Rect | None:
    """A candidate footprint: against a random wall, or centred for a table."""
    length = round(float(rng.uniform(*length_r)), 1)
    depth = round(float(rng.uniform(*depth_r)), 2)
    if kind == "table":
        cx, cy = interior.center
        along_x = interior.width >= interior.height
        hx, hy = (length / 2, depth / 2) if along_x else (depth / 2, length / 2)
        return Rect(round(cx - hx, 2), round(cy - hy, 2), round(cx + hx, 2), round(cy + hy, 2))
    gap = 0.05
    side = int(rng.integers(4))
    along_x = side in (0, 1)  # against the south / north wall
    span = interior.width if along_x else interior.height
    if length > span - 2 * gap:
        return None
    start = round(float(rng.uniform(0, span - length - 2 * gap)), 2) + gap
    if along_x:
        x0 = interior.x0 + start
        y0 = interior.y0 + gap if side == 0 else interior.y1 - gap - depth
        return Rect(round(x0, 2), round(y0, 2), round(x0 + length, 2), round(y0 + depth, 2))
    y0 = interior.y0 + start
    x0 = interior.x0 + gap if side == 2 else interior.x1 - gap - depth
    return Rect(round(x0, 2), round(y0, 2), round(x0 + depth, 2), round(y0 + length, 2))


def _gap(a: Rect, b: Rect) -> float:
    dx = max(a.x0 - b.x1, b.x0 - a.x1, 0.0)
    dy = max(a.y0 - b.y1, b.y0 - a.y1, 0.0)
    return math.hypot(dx, dy)


def _start_quotas(sizes: list[int], n: int) -> list[int]:
    """Split ``n`` starts over rooms with ``sizes`` valid candidates: one per room (the largest
    rooms first if there are more rooms than starts), the rest in proportion to the sizes."""
    order = sorted(range(len(sizes)), key=lambda k: -sizes[k])
    quotas = [0] * len(sizes)
    for k in order[:n]:
        quotas[k] = 1
    left = n - sum(quotas)
    total = sum(sizes)
    shares = [left * sz / total for sz in sizes]
    for k, share in enumerate(shares):
        quotas[k] += int(share)
    by_remainder = sorted(range(len(sizes)), key=lambda k: int(shares[k]) - shares[k])
    for k in by_remainder[: n - sum(quotas)]:
        quotas[k] += 1
    return [min(q, sz) for q, sz in zip(quotas, sizes, strict=True)]


def start_positions(plan: FloorPlan) -> list[tuple[float, float]]:
    """Fifteen valid positions spread over the rooms (deterministic): each room gets a share
    in proportion to its free area; in a room, first the point nearest its centre, then the
    points farthest from every start chosen so far."""
    rooms, candidates = [], []
    clearance = SPAWN_CLEARANCE + _START_MARGIN
    for room in spawn_spaces(plan):
        r = spawn_area(plan, room, clearance)
        if r is None:
            continue
        gx, gy = np.meshgrid(
            np.round(room.rect.x0 + np.arange(0, room.rect.width, _START_GRID), 2),
            np.round(room.rect.y0 + np.arange(0, room.rect.height, _START_GRID), 2),
        )
        inside = (r.x0 <= gx) & (gx <= r.x1) & (r.y0 <= gy) & (gy <= r.y1)
        xy = np.stack([gx[inside], gy[inside]], axis=1)
        xy = xy[spawn_clearance_mask(plan, xy, clearance)]
        if len(xy):
            rooms.append(room)
            candidates.append(xy)
    quotas = _start_quotas([len(xy) for xy in candidates], N_START_POSITIONS)
    if sum(quotas) < N_START_POSITIONS:
        raise RuntimeError(f"{plan.name}: not enough room for {N_START_POSITIONS} starts")
    chosen: list[np.ndarray] = []
    for room, xy, quota in zip(rooms, candidates, quotas, strict=True):
        for j in range(quota):
            if j == 0:
                score = -np.linalg.norm(xy - np.array(room.rect.center), axis=1)
            else:
                score = np.min(np.linalg.norm(xy[:, None] - np.array(chosen)[None], axis=2), 1)
            chosen.append(xy[int(np.argmax(score))])
    return [(float(x), float(y)) for x, y in chosen]
