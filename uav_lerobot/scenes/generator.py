"""Seeded procedural office floors (``gen:<seed>`` scenes) in the training scenes' ranges.

Layout: a corridor spine (2-3 m wide, 6-15 m long) along x with rooms tiled along both sides,
and optionally a second corridor segment at the spine's east end (an L) with rooms tiled along
its east side. Rooms are 3-9 m on each side and at least 3 x 6 m in area; each has a 1-2 m door
to its corridor, some neighbours get a door between them. Desks, tables and tall shelves stand
in the rooms, away from doorways, always leaving room to spawn. Fifteen evaluation positions
(x 4 yaws) are spread over the rooms, so generated floors can be evaluated like test floors.

Lengths are drawn as integer decimetres, so shared walls line up exactly.
"""

from __future__ import annotations

import dataclasses
import math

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
_ROOM_SIDE_DM = (30, 90)
_ROOM_DEPTH_MAX_DM = 80
_ROOM_MIN_AREA_DM2 = 1800  # 18 m2 = 3 x 6 m
_CORRIDOR_WIDTH_DM = (20, 30)
_SPINE_LENGTH_DM = (60, 150)
_CORRIDOR_MAX_LENGTH_DM = 150
_DOOR_WIDTH_DM = (10, 20)
_FURNITURE_GAP = 0.3  # m between furniture pieces
_DOOR_EXTRA_KEEPOUT = 0.2  # m beyond the validation keep-out, also along the wall
_MIN_SPAWN_CELLS = 100  # 0.1 m cells of guaranteed spawn area left in each room
_START_GRID = 0.25  # m
_START_MARGIN = 0.03  # m of extra clearance for evaluation starts
N_START_POSITIONS = 15
START_YAWS_DEG = (0.0, 90.0, 180.0, 270.0)
#: A furniture kind: (name, length range, depth range, height range), metres.
_Piece = tuple[str, tuple[float, float], tuple[float, float], tuple[float, float]]


def generate_floor_plan(seed: int) -> FloorPlan:
    """A valid procedural office floor named ``gen:<seed>`` (split ``generated``).

    The same seed always gives the same plan; ``seed`` must be a non-negative integer.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"generator seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(seed)
    spaces, doors = _layout(rng)
    plan = FloorPlan(
        name=f"gen:{seed}",
        split="generated",
        rooms=tuple(spaces),
        doors=tuple(doors),
        wall_thickness=WALL_THICKNESS,
        source=f"gen:{seed}",
    )
    plan = dataclasses.replace(plan, furniture=tuple(_furnish(plan, rng)))
    starts = EvaluationStarts(tuple(_start_positions(plan)), START_YAWS_DEG)
    n_rooms = len(spawn_spaces(plan))
    area = sum(s.rect.width * s.rect.height for s in plan.rooms)
    plan = dataclasses.replace(
        plan,
        evaluation_starts=starts,
        description=(
            f"Procedural office floor (seed {seed}): {len(plan.rooms) - n_rooms} corridor "
            f"segment(s), {n_rooms} rooms, {area:.0f} m2."
        ),
    )
    validate_floor_plan(plan)
    return plan


def _m(dm: int) -> float:
    return dm / _DM


def _tile(rng: np.random.Generator, total: int) -> list[int]:
    """Split ``total`` decimetres into room widths within ``_ROOM_SIDE_DM``."""
    lo, hi = _ROOM_SIDE_DM
    k = int(rng.integers(math.ceil(total / hi), total // lo + 1))
    widths, left = [], total
    for i in range(k - 1):
        rest = k - i - 1
        w = int(rng.integers(max(lo, left - hi * rest), min(hi, left - lo * rest) + 1))
        widths.append(w)
        left -= w
    return [*widths, left]


def _depth(rng: np.random.Generator, width: int) -> int:
    low = max(_ROOM_SIDE_DM[0], math.ceil(_ROOM_MIN_AREA_DM2 / width))
    return int(rng.integers(low, _ROOM_DEPTH_MAX_DM + 1))


def _door(
    rng: np.random.Generator,
    ident: str,
    a: str,
    b: str,
    axis: str,
    line: float,
    lo: float,
    hi: float,
    max_width_dm: int = _DOOR_WIDTH_DM[1],
) -> Door:
    """A door of random width on wall ``line`` within the shared interval ``[lo, hi]``."""
    width = _m(int(rng.integers(_DOOR_WIDTH_DM[0], max_width_dm + 1)))
    slack = WALL_THICKNESS / 2 + width / 2 + JAMB_WIDTH + 0.01
    along = round(float(rng.uniform(lo + slack, hi - slack)), 2)
    center = (along, line) if axis == "x" else (line, along)
    return Door(ident, (a, b), center, width)


def _layout(rng: np.random.Generator) -> tuple[list[Space], list[Door]]:
    """Corridor spine with rooms both sides, optionally an L-leg with rooms on its east side."""
    cw = int(rng.integers(_CORRIDOR_WIDTH_DM[0], _CORRIDOR_WIDTH_DM[1] + 1))
    length = int(rng.integers(_SPINE_LENGTH_DM[0], _SPINE_LENGTH_DM[1] + 1))
    spaces = [Space("corridor", "corridor", Rect(0.0, 0.0, _m(length), _m(cw)))]
    doors: list[Door] = []
    for side, label in ((1, "n"), (-1, "s")):
        x, previous = 0, None
        for k, w in enumerate(_tile(rng, length)):
            d = _depth(rng, w)
            y0, y1 = (cw, cw + d) if side > 0 else (-d, 0)
            room = Space(f"office_{label}{k + 1}", "room", Rect(_m(x), _m(y0), _m(x + w), _m(y1)))
            spaces.append(room)
            line = _m(cw) if side > 0 else 0.0
            doors.append(
                _door(rng, f"d_{room.id}", room.id, "corridor", "x", line, _m(x), _m(x + w))
            )
            if previous is not None and rng.random() < 0.35:
                pr = previous.rect
                lo, hi = (
                    (_m(cw), min(pr.y1, room.rect.y1))
                    if side > 0
                    else (max(pr.y0, room.rect.y0), 0.0)
                )
                doors.append(
                    _door(
                        rng, f"d_{previous.id}_{room.id}", previous.id, room.id, "y", _m(x), lo, hi
                    )
                )
            previous = room
            x += w
    if rng.random() < 0.5:
        spaces, doors = _add_leg(rng, spaces, doors, length, cw)
    return spaces, doors


def _add_leg(
    rng: np.random.Generator, spaces: list[Space], doors: list[Door], x_dm: int, cw: int
) -> tuple[list[Space], list[Door]]:
    """A second corridor segment at the spine's east end, running north or south, with rooms."""
    lw = int(rng.integers(_CORRIDOR_WIDTH_DM[0], _CORRIDOR_WIDTH_DM[1] + 1))
    extra = int(rng.integers(_ROOM_SIDE_DM[0], _CORRIDOR_MAX_LENGTH_DM - cw + 1))
    y0, y1 = (0, cw + extra) if rng.random() < 0.5 else (-extra, cw)
    leg = Space("corridor_east", "corridor", Rect(_m(x_dm), _m(y0), _m(x_dm + lw), _m(y1)))
    # The spine's end wall is only `cw` long: leave room for the corner walls and jambs.
    max_w = min(_DOOR_WIDTH_DM[1], int((_m(cw) - WALL_THICKNESS - 2 * JAMB_WIDTH) * _DM) - 1)
    doors = [
        *doors,
        _door(rng, "d_corridor_east", "corridor", leg.id, "y", _m(x_dm), 0.0, _m(cw), max_w),
    ]
    spaces = [*spaces, leg]
    y = y0
    for k, w in enumerate(_tile(rng, y1 - y0)):
        d = _depth(rng, w)
        room = Space(
            f"office_e{k + 1}", "room", Rect(_m(x_dm + lw), _m(y), _m(x_dm + lw + d), _m(y + w))
        )
        spaces.append(room)
        doors.append(
            _door(rng, f"d_{room.id}", room.id, leg.id, "y", _m(x_dm + lw), _m(y), _m(y + w))
        )
        y += w
    return spaces, doors


def _door_zones(plan: FloorPlan, room: Space) -> list[Rect]:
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


def _furnish(plan: FloorPlan, rng: np.random.Generator) -> list[Furniture]:
    """Wall-hugging desks, shelves and cabinets (plus a meeting table in large rooms)."""
    out: list[Furniture] = []
    half_t = WALL_THICKNESS / 2
    for room in spawn_spaces(plan):
        r = room.rect
        interior = Rect(r.x0 + half_t, r.y0 + half_t, r.x1 - half_t, r.y1 - half_t)
        zones = _door_zones(plan, room)
        placed: list[Rect] = []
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


def _start_positions(plan: FloorPlan) -> list[tuple[float, float]]:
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
