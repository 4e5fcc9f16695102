"""Figures drawn with OpenCV: coverage per scene per policy (like the thesis's Fig. 7.6) and
average visitation maps over the floor plan (like its Figs. 7.3-7.5)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from uav_lerobot.evaluation.visitation import VisitationMap
from uav_lerobot.scenes.render import MARGIN_M, WALL_COLOR, floor_plan_image
from uav_lerobot.scenes.schema import FloorPlan

Color = tuple[int, int, int]
#: Policy colours (RGB), cycled.
PALETTE: tuple[Color, ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_BLACK: Color = (30, 30, 30)
_GRID: Color = (225, 225, 225)
_WHITE: Color = (255, 255, 255)


def _text(
    img: np.ndarray,
    text: str,
    org: tuple[int, int],
    scale: float = 0.5,
    color: Color = _BLACK,
    anchor: str = "left",
    thickness: int = 1,
) -> None:
    """Draw ``text`` vertically centred on ``org``: starting, centred or ending there."""
    (w, h), _ = cv2.getTextSize(text, _FONT, scale, thickness)
    x = {"left": org[0], "centre": org[0] - w // 2, "right": org[0] - w}[anchor]
    cv2.putText(img, text, (x, org[1] + h // 2), _FONT, scale, color, thickness, cv2.LINE_AA)


def _vertical_text(img: np.ndarray, text: str, centre: tuple[int, int], scale: float = 0.5) -> None:
    (w, h), base = cv2.getTextSize(text, _FONT, scale, 1)
    patch = np.full((h + base + 4, w + 4, 3), _WHITE, np.uint8)
    cv2.putText(patch, text, (2, h + 2), _FONT, scale, _BLACK, 1, cv2.LINE_AA)
    patch = cv2.rotate(patch, cv2.ROTATE_90_COUNTERCLOCKWISE)
    y0, x0 = centre[1] - patch.shape[0] // 2, centre[0] - patch.shape[1] // 2
    img[y0 : y0 + patch.shape[0], x0 : x0 + patch.shape[1]] = patch


def coverage_bar_chart(
    coverage: Mapping[str, Mapping[str, tuple[float, float]]],
    scenes: Sequence[str],
    title: str = "Area coverage per scene (mean +/- std)",
    size: tuple[int, int] = (1000, 560),
) -> np.ndarray:
    """Grouped bars: for each scene, one bar per policy at its mean coverage (%) with a
    ± std error bar. ``coverage[policy][scene] = (mean, std)``; an RGB uint8 image."""
    width, height = size
    policies = list(coverage)
    img = np.full((height, width, 3), _WHITE, np.uint8)
    left, right, top, bottom = 80, 30, 90, 60
    x0, x1, y0, y1 = left, width - right, top, height - bottom  # plot box, y0 at 100 %

    def y_of(v: float) -> int:
        return round(y1 - (y1 - y0) * min(max(v, 0.0), 100.0) / 100.0)

    _text(img, title, (width // 2, 24), 0.7, anchor="centre", thickness=2)
    for v in range(0, 101, 20):
        cv2.line(img, (x0, y_of(v)), (x1, y_of(v)), _GRID, 1)
        _text(img, f"{v}", (x0 - 8, y_of(v)), 0.45, anchor="right")
    _vertical_text(img, "coverage %", (24, (y0 + y1) // 2))
    cv2.line(img, (x0, y0), (x0, y1), _BLACK, 1)
    cv2.line(img, (x0, y1), (x1, y1), _BLACK, 1)

    group = (x1 - x0) / max(len(scenes), 1)
    bar = min(group * 0.8 / max(len(policies), 1), 120.0)
    for i, scene in enumerate(scenes):
        gx = x0 + (i + 0.5) * group - bar * len(policies) / 2
        _text(img, scene, (round(x0 + (i + 0.5) * group), y1 + 20), 0.55, anchor="centre")
        for j, policy in enumerate(policies):
            if scene not in coverage[policy]:
                continue
            mean, std = coverage[policy][scene]
            bx0, bx1 = round(gx + j * bar + 2), round(gx + (j + 1) * bar - 2)
            cv2.rectangle(img, (bx0, y_of(mean)), (bx1, y1), PALETTE[j % len(PALETTE)], -1)
            cx = (bx0 + bx1) // 2
            lo, hi = y_of(mean - std), y_of(mean + std)
            cap = max(3, (bx1 - bx0) // 6)
            cv2.line(img, (cx, lo), (cx, hi), _BLACK, 2)
            for y in (lo, hi):
                cv2.line(img, (cx - cap, y), (cx + cap, y), _BLACK, 2)
            _text(img, f"{mean:.1f}", (cx, hi - 12), 0.42, anchor="centre")

    lx = x0 + 10
    for j, policy in enumerate(policies):
        cv2.rectangle(img, (lx, 50), (lx + 16, 66), PALETTE[j % len(PALETTE)], -1)
        _text(img, policy, (lx + 22, 58), 0.5)
        lx += 22 + cv2.getTextSize(policy, _FONT, 0.5, 1)[0][0] + 24
    return img


def heat_overlay(
    plan: FloorPlan, vmap: VisitationMap, fraction: np.ndarray, px_per_m: float, alpha: float = 0.8
) -> np.ndarray:
    """The floor plan with ``fraction`` ((ny, nx) in [0, 1] on the map's grid) as a heat map
    (viridis) over every cell above 0; walls stay drawn. RGB uint8."""
    base, to_px = floor_plan_image(plan, px_per_m, starts=False)
    spec = vmap.spec
    s = spec.resolution * px_per_m
    m = np.array(
        [
            [s, 0.0, (spec.origin[0] + spec.resolution / 2 - to_px.x_min) * px_per_m],
            [0.0, -s, (to_px.y_max - spec.origin[1] - spec.resolution / 2) * px_per_m],
        ]
    )
    # Row iy of the grid grows with world y; warp it into image rows (y up).
    size = (base.shape[1], base.shape[0])
    warped = cv2.warpAffine(fraction.astype(np.float32), m, size, flags=cv2.INTER_NEAREST)
    colors = cv2.cvtColor(
        cv2.applyColorMap(np.round(warped * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS),
        cv2.COLOR_BGR2RGB,
    )
    show = (warped > 0) & ~np.all(base == WALL_COLOR, axis=2)
    out = base.copy()
    out[show] = (alpha * colors[show] + (1 - alpha) * base[show]).astype(np.uint8)
    for x, y, yaw in vmap.starts:
        c = to_px(x, y)
        tip = (
            round(c[0] + 0.4 * px_per_m * np.cos(yaw)),
            round(c[1] - 0.4 * px_per_m * np.sin(yaw)),
        )
        cv2.arrowedLine(out, c, tip, (230, 30, 30), 2, cv2.LINE_AA, tipLength=0.4)
        cv2.circle(out, c, 3, _WHITE, -1, cv2.LINE_AA)
    return out


def _colorbar(height: int) -> np.ndarray:
    bar = np.full((height, 90, 3), _WHITE, np.uint8)
    ramp = np.linspace(255, 0, height - 40).astype(np.uint8)[:, None]
    colors = cv2.cvtColor(cv2.applyColorMap(ramp, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    bar[20:-20, 10:30] = np.repeat(colors, 20, axis=1)
    for frac in (0.0, 0.5, 1.0):
        y = round(20 + (1 - frac) * (height - 41))
        _text(bar, f"{frac * 100:.0f} %", (34, y), 0.45)
    _text(bar, "of episodes", (45, height - 8), 0.35, anchor="centre")
    return bar


def _fitting_scale(text: str, width: int, scale: float) -> float:
    text_width = cv2.getTextSize(text, _FONT, scale, 1)[0][0]
    return scale * min(1.0, (width - 10) / max(text_width, 1))


def visitation_figure(
    plan: FloorPlan, vmap: VisitationMap, title: str, min_panel_px: int = 480
) -> np.ndarray:
    """Two panels over the floor plan: fraction of episodes whose drone swept each cell, and
    fraction whose final map observed it; red arrows mark the starts. RGB uint8.

    The scale is 30 px/m, more for floors narrower than ``min_panel_px``."""
    px_per_m = max(30.0, min_panel_px / (plan.bounds.width + 2 * MARGIN_M))
    swept, observed = vmap.fractions()
    panels = []
    for frac, label in ((swept, "swept by the drone"), (observed, "observed in the final map")):
        img = heat_overlay(plan, vmap, frac, px_per_m)
        head = np.full((30, img.shape[1], 3), _WHITE, np.uint8)
        scale = _fitting_scale(label, img.shape[1], 0.55)
        _text(head, label, (img.shape[1] // 2, 15), scale, anchor="centre")
        panels.append(np.vstack([head, img]))
    body = np.hstack([panels[0], np.full((panels[0].shape[0], 12, 3), _WHITE, np.uint8), panels[1]])
    body = np.hstack([body, _colorbar(body.shape[0])])
    header = np.full((40, body.shape[1], 3), _WHITE, np.uint8)
    scale = _fitting_scale(title, body.shape[1], 0.7)
    _text(header, title, (body.shape[1] // 2, 20), scale, anchor="centre", thickness=2)
    return np.vstack([header, body])


def _nice_ticks(lo: float, hi: float, count: int = 5) -> np.ndarray:
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        lo, hi = (lo - 1.0, lo + 1.0) if np.isfinite(lo) else (0.0, 1.0)
    raw = (hi - lo) / count
    step = 10 ** np.floor(np.log10(raw))
    step *= min((m for m in (1, 2, 5, 10) if m * step >= raw), default=10)
    return np.arange(np.ceil(lo / step) * step, hi + step * 1e-9, step)


def _tick_label(v: float) -> str:
    if abs(v) >= 1e4:
        return f"{v / 1e3:g}k"
    return f"{v:.4g}"


def line_chart(
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    title: str,
    xlabel: str,
    ylabel: str,
    size: tuple[int, int] = (480, 300),
) -> np.ndarray:
    """One panel of lines, ``series[name] = (x, y)`` (NaN y values leave gaps); a legend when
    there is more than one series. An RGB uint8 image."""
    width, height = size
    img = np.full((height, width, 3), _WHITE, np.uint8)
    left, right, top, bottom = 62, 14, 34, 44
    x0, x1, y0, y1 = left, width - right, top, height - bottom
    xs = [np.asarray(x, float) for x, _ in series.values()]
    ys = [np.asarray(y, float) for _, y in series.values()]
    all_x = np.concatenate(xs) if xs else np.zeros(0)
    all_y = np.concatenate(ys) if ys else np.zeros(0)
    all_y = all_y[np.isfinite(all_y)]
    xlo, xhi = (float(all_x.min()), float(all_x.max())) if all_x.size else (0.0, 1.0)
    ylo, yhi = (float(all_y.min()), float(all_y.max())) if all_y.size else (0.0, 1.0)
    if yhi - ylo < 1e-12:
        ylo, yhi = ylo - 0.5 * max(abs(ylo), 1.0), yhi + 0.5 * max(abs(yhi), 1.0)
    if xhi - xlo < 1e-12:
        xlo, xhi = xlo - 1.0, xhi + 1.0

    def px(x: np.ndarray) -> np.ndarray:
        return x0 + (x - xlo) / (xhi - xlo) * (x1 - x0)

    def py(y: np.ndarray) -> np.ndarray:
        return y1 - (y - ylo) / (yhi - ylo) * (y1 - y0)

    for t in _nice_ticks(ylo, yhi):
        y = int(round(py(np.float64(t))))
        cv2.line(img, (x0, y), (x1, y), _GRID, 1)
        _text(img, _tick_label(float(t)), (x0 - 6, y), 0.38, anchor="right")
    for t in _nice_ticks(xlo, xhi):
        x = int(round(px(np.float64(t))))
        cv2.line(img, (x, y1), (x, y1 + 4), _BLACK, 1)
        _text(img, _tick_label(float(t)), (x, y1 + 13), 0.38, anchor="centre")
    cv2.rectangle(img, (x0, y0), (x1, y1), _BLACK, 1)
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        color = PALETTE[k % len(PALETTE)]
        ok = np.isfinite(y)
        for run in np.split(np.arange(len(y)), np.flatnonzero(np.diff(ok.astype(int))) + 1):
            run = run[ok[run]]
            if len(run) == 1:
                cv2.circle(img, (int(px(x[run[0]])), int(py(y[run[0]]))), 2, color, -1)
            elif len(run) > 1:
                pts = np.stack([px(x[run]), py(y[run])], axis=1).round().astype(np.int32)
                cv2.polylines(img, [pts], False, color, 2, cv2.LINE_AA)
    _text(img, title, (width // 2, 14), 0.5, anchor="centre")
    _text(img, xlabel, ((x0 + x1) // 2, height - 10), 0.42, anchor="centre")
    _vertical_text(img, ylabel, (13, (y0 + y1) // 2), 0.42)
    if len(series) > 1:
        for k, name in enumerate(series):
            color = PALETTE[k % len(PALETTE)]
            yy = y0 + 12 + 16 * k
            cv2.line(img, (x0 + 8, yy), (x0 + 26, yy), color, 2)
            _text(img, name, (x0 + 30, yy), 0.38)
    return img


def panel_grid(panels: Sequence[np.ndarray], columns: int = 3) -> np.ndarray:
    """Equal-sized RGB panels tiled row by row (blank tiles fill the last row)."""
    if not panels:
        raise ValueError("no panels to tile")
    h, w = panels[0].shape[:2]
    rows = -(-len(panels) // columns)
    out = np.full((rows * h, columns * w, 3), _WHITE, np.uint8)
    for i, panel in enumerate(panels):
        r, c = divmod(i, columns)
        out[r * h : (r + 1) * h, c * w : (c + 1) * w] = panel
    return out
