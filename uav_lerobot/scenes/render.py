"""Top-down images of floor plans (OpenCV drawing), for docs, the CLI and trajectory plots.

World y points up in the image. Colours: space floors light (corridors bluish, open spaces
greenish), walls dark, door frames orange (the ``door`` semantic colour), furniture magenta
(tall pieces, which block at flight height, darker), evaluation starts as blue arrows labelled
with their position index, space ids as labels and a 1 m scale bar.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uav_lerobot.scenes.geometry import Box, scene_boxes
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.scenes.semantics import SEMANTIC_COLORS, SemanticClass
from uav_lerobot.sim.spec import DEFAULT_DRONE

Color = tuple[int, int, int]
BACKGROUND: Color = (255, 255, 255)
FLOOR_COLORS: dict[str, Color] = {
    "room": (240, 234, 220),
    "corridor": (222, 230, 242),
    "open": (228, 240, 224),
}
WALL_COLOR: Color = (55, 55, 60)
DOOR_COLOR: Color = SEMANTIC_COLORS[SemanticClass.DOOR]
FURNITURE_LOW_COLOR: Color = (226, 160, 208)
FURNITURE_TALL_COLOR: Color = (140, 30, 110)
START_COLOR: Color = (30, 90, 220)
TEXT_COLOR: Color = (70, 70, 70)
MARGIN_M = 0.8
_FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class WorldToPixel:
    """Maps world ``(x, y)`` metres to image ``(col, row)`` pixels (world y up = image up)."""

    px_per_m: float
    x_min: float  # world x at column 0
    y_max: float  # world y at row 0

    def __call__(self, x: float, y: float) -> tuple[int, int]:
        """Pixel ``(col, row)`` of world point ``(x, y)``."""
        return (
            round((x - self.x_min) * self.px_per_m),
            round((self.y_max - y) * self.px_per_m),
        )

    def many(self, xy: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) int32 of world points ``xy`` (N, 2), ready for ``cv2.polylines``."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        cols = (xy[:, 0] - self.x_min) * self.px_per_m
        rows = (self.y_max - xy[:, 1]) * self.px_per_m
        return np.round(np.stack([cols, rows], axis=1)).astype(np.int32)


def _fill_box(img: np.ndarray, to_px: WorldToPixel, box: Box, color: Color) -> None:
    cv2.fillPoly(img, [to_px.many(np.array(box.footprint()))], color)


def _text(
    img: np.ndarray, text: str, org: tuple[int, int], scale: float, color: Color, centre: bool
) -> None:
    """Draw ``text`` centred on ``org``, or on a white label with its top-left corner at ``org``."""
    (w, h), base = cv2.getTextSize(text, _FONT, scale, 1)
    x, y = (org[0] - w // 2, org[1] + h // 2) if centre else (org[0], org[1] + h)
    if not centre:
        cv2.rectangle(img, (x - 2, y - h - 2), (x + w + 2, y + base), BACKGROUND, -1)
    cv2.putText(img, text, (x, y), _FONT, scale, color, 1, cv2.LINE_AA)


def floor_plan_image(
    plan: FloorPlan, px_per_m: float = 40.0, starts: bool = True
) -> tuple[np.ndarray, WorldToPixel]:
    """Draw ``plan`` top-down: an HxWx3 uint8 RGB image and the world-to-pixel map used."""
    if px_per_m <= 0:
        raise ValueError(f"px_per_m must be > 0, got {px_per_m}")
    b = plan.bounds
    to_px = WorldToPixel(px_per_m, b.x0 - MARGIN_M, b.y1 + MARGIN_M)
    width = int(np.ceil((b.width + 2 * MARGIN_M) * px_per_m))
    height = int(np.ceil((b.height + 2 * MARGIN_M) * px_per_m))
    img = np.full((height, width, 3), BACKGROUND, dtype=np.uint8)
    font = max(px_per_m / 100.0, 0.3)

    for s in plan.rooms:
        r = s.rect
        cv2.rectangle(img, to_px(r.x0, r.y1), to_px(r.x1, r.y0), FLOOR_COLORS[s.kind], -1)

    boxes = [
        bx
        for bx in scene_boxes(plan)
        if bx.semantic not in (SemanticClass.FLOOR, SemanticClass.CEILING)
    ]
    tall = DEFAULT_DRONE.flight_height - DEFAULT_DRONE.half_size[2]
    for bx in boxes:
        if bx.name.startswith("furniture_"):
            color = FURNITURE_TALL_COLOR if bx.z_range[1] > tall else FURNITURE_LOW_COLOR
            _fill_box(img, to_px, bx, color)
            outline = to_px.many(np.array(bx.footprint()))
            cv2.polylines(img, [outline], True, FURNITURE_TALL_COLOR, 1)
    for bx in boxes:
        if bx.name.startswith(("wall_", "partition_")) and bx.z_range[0] < 1e-6:
            _fill_box(img, to_px, bx, WALL_COLOR)
    for bx in boxes:
        if bx.name.startswith("door_") and bx.name.endswith("_head"):
            cv2.polylines(img, [to_px.many(np.array(bx.footprint()))], True, DOOR_COLOR, 1)
        elif bx.semantic == SemanticClass.DOOR and bx.z_range[0] < 1e-6:
            _fill_box(img, to_px, bx, DOOR_COLOR)

    if starts and plan.evaluation_starts is not None:
        arrow = 0.35 * px_per_m
        for j, (x, y) in enumerate(plan.evaluation_starts.positions):
            c = to_px(x, y)
            for yaw_deg in plan.evaluation_starts.yaws_deg:
                a = np.radians(yaw_deg)
                tip = (round(c[0] + arrow * np.cos(a)), round(c[1] - arrow * np.sin(a)))
                cv2.arrowedLine(img, c, tip, START_COLOR, 1, cv2.LINE_AA, tipLength=0.35)
            cv2.circle(img, c, max(2, round(0.06 * px_per_m)), START_COLOR, -1, cv2.LINE_AA)
            label = (c[0] + round(0.3 * px_per_m), c[1] - round(0.3 * px_per_m))
            _text(img, str(j), label, font * 0.9, START_COLOR, centre=True)

    for s in plan.rooms:
        corner = to_px(s.rect.x0 + plan.wall_thickness + 0.1, s.rect.y1 - plan.wall_thickness - 0.1)
        _text(img, s.id, corner, font, TEXT_COLOR, centre=False)

    x0, y0 = to_px(b.x0, b.y0 - MARGIN_M / 2)
    x1 = to_px(b.x0 + 1.0, b.y0)[0]
    cv2.line(img, (x0, y0), (x1, y0), WALL_COLOR, 2)
    for x in (x0, x1):
        cv2.line(img, (x, y0 - 4), (x, y0 + 4), WALL_COLOR, 2)
    _text(
        img,
        "1 m",
        ((x0 + x1) // 2, y0 - round(0.18 * px_per_m)),
        font * 0.9,
        WALL_COLOR,
        centre=True,
    )
    return img, to_px


def write_png(img: np.ndarray, path: str) -> None:
    """Write an RGB image as PNG; raise ``OSError`` if OpenCV cannot write it."""
    if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write image to {path}")
