"""Derived 3-D geometry of a floor plan: every wall, door frame, furniture, floor and ceiling box.

This is the single place where a :class:`~uav_lerobot.scenes.schema.FloorPlan` becomes solid
geometry; the MJCF builder, the explorable-area rasteriser, validation and the top-down render
all consume :func:`scene_boxes`.

Walls are centred on space edges. Collinear edges are merged, so a wall shared by two rooms is a
single box, and every wall box is extended by half a thickness at both ends to close corners.
A doorway of clear width ``w`` cuts ``w`` plus two jambs out of its wall; the jambs (full door
height) and the head above the opening are labelled ``door``, the wall above the head ``wall``.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

from uav_lerobot.scenes.schema import Door, FloorPlan
from uav_lerobot.scenes.semantics import SemanticClass

#: Width of a door jamb along the wall (m).
JAMB_WIDTH = 0.08
#: Jambs stand this much proud of the wall on each face (m), so the frame reads as a frame.
JAMB_PROUD = 0.02
#: Height of the door head (lintel) above the opening (m).
HEAD_HEIGHT = 0.12
#: Thickness of the floor and ceiling slabs (m).
SLAB_THICKNESS = 0.1
_EPS = 1e-6


@dataclass(frozen=True)
class Box:
    """A solid box: centre ``(x, y, z)``, half sizes ``(hx, hy, hz)``, rotated ``yaw`` about z."""

    name: str
    semantic: SemanticClass
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float = 0.0

    @property
    def z_range(self) -> tuple[float, float]:
        """Bottom and top heights."""
        return (self.center[2] - self.half[2], self.center[2] + self.half[2])

    def spans_height(self, z_low: float, z_high: float) -> bool:
        """Whether the box overlaps the horizontal slab ``[z_low, z_high]``."""
        bottom, top = self.z_range
        return bottom < z_high and top > z_low

    def footprint(self) -> list[tuple[float, float]]:
        """The four ground-plane corners, counter-clockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.half[0], self.half[1]
        cx, cy = self.center[0], self.center[1]
        return [
            (cx + c * dx - s * dy, cy + s * dx + c * dy)
            for dx, dy in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
        ]


@dataclass(frozen=True)
class DoorPlacement:
    """Where a door sits: on a wall along ``axis``.

    ``axis`` 'x': the wall runs along x at y = ``line``; 'y': along y at x = ``line``.
    """

    axis: str
    line: float
    along: float  # centre coordinate along the wall


def door_placement(plan: FloorPlan, door: Door, tol: float = 1e-6) -> DoorPlacement | None:
    """Locate ``door`` on an edge shared by its two rooms, or ``None`` if it is not on one."""
    try:
        a, b = plan.space(door.rooms[0]).rect, plan.space(door.rooms[1]).rect
    except KeyError:
        return None
    cx, cy = door.center
    # Horizontal shared edge (wall along x at y = cy).
    for ya, yb in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(ya - yb) < tol and abs(cy - ya) < tol:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if lo - tol <= cx <= hi + tol:
                return DoorPlacement("x", ya, cx)
    for xa, xb in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(xa - xb) < tol and abs(cx - xa) < tol:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if lo - tol <= cy <= hi + tol:
                return DoorPlacement("y", xa, cy)
    return None


def shared_edge_interval(plan: FloorPlan, door: Door) -> tuple[float, float] | None:
    """The interval along the wall that both rooms of ``door`` share, or ``None``."""
    place = door_placement(plan, door)
    if place is None:
        return None
    a, b = plan.space(door.rooms[0]).rect, plan.space(door.rooms[1]).rect
    if place.axis == "x":
        return (max(a.x0, b.x0), min(a.x1, b.x1))
    return (max(a.y0, b.y0), min(a.y1, b.y1))


def door_cut_halfwidth(door: Door) -> float:
    """Half of the wall length a doorway removes: clear opening plus both jambs."""
    return door.width / 2 + JAMB_WIDTH


def _union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1] + _EPS:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def _subtract(
    intervals: list[tuple[float, float]], cuts: list[tuple[float, float]]
) -> list[tuple[float, float]]:
    out = intervals
    for c0, c1 in cuts:
        nxt = []
        for lo, hi in out:
            if c1 <= lo or c0 >= hi:
                nxt.append((lo, hi))
                continue
            if c0 > lo + _EPS:
                nxt.append((lo, c0))
            if c1 < hi - _EPS:
                nxt.append((c1, hi))
        out = nxt
    return out


def wall_lines(plan: FloorPlan) -> dict[tuple[str, float], list[tuple[float, float]]]:
    """Merged wall centre-line intervals keyed by ``(axis, line)``, before doors are cut."""
    lines: dict[tuple[str, float], list[tuple[float, float]]] = defaultdict(list)
    for s in plan.rooms:
        r = s.rect
        lines[("x", round(r.y0, 6))].append((r.x0, r.x1))
        lines[("x", round(r.y1, 6))].append((r.x0, r.x1))
        lines[("y", round(r.x0, 6))].append((r.y0, r.y1))
        lines[("y", round(r.x1, 6))].append((r.y0, r.y1))
    return {key: _union(iv) for key, iv in lines.items()}


def _wall_box(
    name: str,
    axis: str,
    line: float,
    lo: float,
    hi: float,
    z0: float,
    z1: float,
    thickness: float,
    semantic: SemanticClass,
) -> Box:
    mid, half_len = (lo + hi) / 2, (hi - lo) / 2
    z_c, z_h = (z0 + z1) / 2, (z1 - z0) / 2
    if axis == "x":
        return Box(name, semantic, (mid, line, z_c), (half_len, thickness / 2, z_h))
    return Box(name, semantic, (line, mid, z_c), (thickness / 2, half_len, z_h))


def scene_boxes(plan: FloorPlan) -> list[Box]:
    """Every solid part of the scene as boxes, in a stable order.

    Order: floor, ceiling, walls, door frames, partitions, furniture.
    """
    t = plan.wall_thickness
    h = plan.ceiling_height
    b = plan.bounds
    cx, cy = b.center
    boxes = [
        Box(
            "floor",
            SemanticClass.FLOOR,
            (cx, cy, -SLAB_THICKNESS / 2),
            (b.width / 2, b.height / 2, SLAB_THICKNESS / 2),
        ),
        Box(
            "ceiling",
            SemanticClass.CEILING,
            (cx, cy, h + SLAB_THICKNESS / 2),
            (b.width / 2, b.height / 2, SLAB_THICKNESS / 2),
        ),
    ]

    cuts: dict[tuple[str, float], list[tuple[float, float]]] = defaultdict(list)
    placements = []
    for door in plan.doors:
        place = door_placement(plan, door)
        if place is None:
            continue  # validation reports it; geometry just skips it
        key = (place.axis, round(place.line, 6))
        half = door_cut_halfwidth(door)
        cuts[key].append((place.along - half, place.along + half))
        placements.append((door, place))

    for (axis, line), intervals in sorted(wall_lines(plan).items()):
        pieces = _subtract(intervals, sorted(cuts.get((axis, line), [])))
        for k, (lo, hi) in enumerate(pieces):
            # Extend only at real wall ends (not at door cuts) to close corners.
            ext_lo = t / 2 if any(abs(lo - iv[0]) < _EPS for iv in intervals) else 0.0
            ext_hi = t / 2 if any(abs(hi - iv[1]) < _EPS for iv in intervals) else 0.0
            box = _wall_box(
                f"wall_{axis}{line:g}_{k}",
                axis,
                line,
                lo - ext_lo,
                hi + ext_hi,
                0.0,
                h,
                t,
                SemanticClass.WALL,
            )
            boxes.append(box)

    for door, place in placements:
        dh = min(plan.door_height, h)
        head_top = min(dh + HEAD_HEIGHT, h)
        half_open = door.width / 2
        frame_t = t + 2 * JAMB_PROUD
        for side, (lo, hi) in (
            ("left", (place.along - half_open - JAMB_WIDTH, place.along - half_open)),
            ("right", (place.along + half_open, place.along + half_open + JAMB_WIDTH)),
        ):
            boxes.append(
                _wall_box(
                    f"door_{door.id}_jamb_{side}",
                    place.axis,
                    place.line,
                    lo,
                    hi,
                    0.0,
                    dh,
                    frame_t,
                    SemanticClass.DOOR,
                )
            )
        lo, hi = place.along - half_open - JAMB_WIDTH, place.along + half_open + JAMB_WIDTH
        boxes.append(
            _wall_box(
                f"door_{door.id}_head",
                place.axis,
                place.line,
                lo,
                hi,
                dh,
                head_top,
                frame_t,
                SemanticClass.DOOR,
            )
        )
        if head_top < h - _EPS:
            boxes.append(
                _wall_box(
                    f"door_{door.id}_above",
                    place.axis,
                    place.line,
                    lo,
                    hi,
                    head_top,
                    h,
                    t,
                    SemanticClass.WALL,
                )
            )

    for w in plan.walls:
        (x0, y0), (x1, y1) = w.start, w.end
        length = math.hypot(x1 - x0, y1 - y0)
        wt = w.thickness if w.thickness is not None else t
        boxes.append(
            Box(
                f"partition_{w.id}",
                SemanticClass.from_name(w.semantic),
                ((x0 + x1) / 2, (y0 + y1) / 2, h / 2),
                (length / 2 + wt / 2, wt / 2, h / 2),
                math.atan2(y1 - y0, x1 - x0),
            )
        )

    for f in plan.furniture:
        fx, fy = f.rect.center
        fh = min(f.height, h)
        boxes.append(
            Box(
                f"furniture_{f.id}",
                SemanticClass.from_name(f.semantic),
                (fx, fy, fh / 2),
                (f.rect.width / 2, f.rect.height / 2, fh / 2),
            )
        )
    return boxes
