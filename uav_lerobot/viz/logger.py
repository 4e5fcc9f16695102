"""Log an :class:`~uav_lerobot.viz.episode.Episode` to a Rerun recording, column by column.

Everything per step goes out with ``send_columns`` (one call per entity for the whole episode)
on two timelines: ``step`` (sequence) and ``sim_time`` (duration, seconds). The map lives in the
pixel space of the floor-plan image (x right, y down): the world grid is placed over it with a
static transform and the trajectory and pose are converted to plan pixels. See ``docs/viz.md``
for the entity tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from uav_lerobot.mapping.cells import MAP_CLASS_COLORS, MAP_CLASS_NAMES, CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.render import WorldToPixel, floor_plan_image
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.scenes.semantics import SEMANTIC_COLORS, SEMANTIC_NAMES
from uav_lerobot.sim.spec import DEFAULT_CAMERA
from uav_lerobot.viz.episode import Episode

STEP = "step"
SIM_TIME = "sim_time"
#: Plan image resolution (pixels per metre): the unit of the map space.
MAP_PX_PER_M = 40.0

MAP_PLAN = "/map/plan"
MAP_GRID = "/map/grid"
MAP_TRAJECTORY = "/map/trajectory"
MAP_DRONE = "/map/drone"
MAP_HEADING = "/map/heading"
CAMERA_DEPTH = "/camera/depth"
CAMERA_SEMANTIC = "/camera/semantic"
EGOCENTRIC = "/egocentric/occupancy"
PLOT_FORWARD = "/plots/action/forward"
PLOT_YAW_RATE = "/plots/action/yaw_rate"
PLOT_REWARD = "/plots/reward"
PLOT_COVERAGE = "/plots/coverage"
EVENTS = "/events"

#: World-grid colours (RGBA), drawn over the plan: unknown is transparent so the plan shows.
CELL_COLORS: dict[CellState, tuple[int, int, int, int]] = {
    CellState.UNKNOWN: (0, 0, 0, 0),
    CellState.FREE: (40, 130, 255, 110),
    CellState.OCCUPIED: (20, 20, 20, 230),
}
_HEADING_PX = 0.5 * MAP_PX_PER_M  # arrow length: 0.5 m


@dataclass(frozen=True)
class MapFrame:
    """The floor-plan image and the world-to-pixel map of the ``/map`` space."""

    image: np.ndarray  # (H, W, 3) uint8 RGB
    to_px: WorldToPixel

    @classmethod
    def for_plan(cls, plan: FloorPlan, px_per_m: float = MAP_PX_PER_M) -> MapFrame:
        """Draw ``plan`` (without evaluation starts) at ``px_per_m``."""
        image, to_px = floor_plan_image(plan, px_per_m, starts=False)
        return cls(image, to_px)

    def pixels(self, xy: np.ndarray) -> np.ndarray:
        """Continuous plan-image coordinates (N, 2) float32 of world points ``xy`` (N, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        t = self.to_px
        cols = (xy[:, 0] - t.x_min) * t.px_per_m
        rows = (t.y_max - xy[:, 1]) * t.px_per_m
        return np.stack([cols, rows], axis=1).astype(np.float32)

    def grid_transform(self, spec: GridSpec) -> rr.Transform3D:
        """Places a vertically flipped grid image (row 0 = north edge) over the plan image."""
        x0, y0 = spec.origin
        corner = self.pixels(np.array([[x0, y0 + spec.ny * spec.resolution]]))[0]
        scale = spec.resolution * self.to_px.px_per_m
        return rr.Transform3D(translation=[corner[0], corner[1], 0.0], scale=[scale, scale, 1.0])


def _annotation(names: tuple[str, ...], colors: list[tuple[int, ...]]) -> rr.AnnotationContext:
    return rr.AnnotationContext(
        [
            rr.AnnotationInfo(id=i, label=n, color=c)
            for i, (n, c) in enumerate(zip(names, colors, strict=True))
        ]
    )


def cell_annotation() -> rr.AnnotationContext:
    """World-grid classes: :class:`CellState` names with :data:`CELL_COLORS`."""
    states = list(CellState)
    return _annotation(tuple(s.name.lower() for s in states), [CELL_COLORS[s] for s in states])


def semantic_annotation() -> rr.AnnotationContext:
    """The 6 semantic classes with their display colours."""
    return _annotation(SEMANTIC_NAMES, list(SEMANTIC_COLORS))


def map_class_annotation() -> rr.AnnotationContext:
    """Egocentric-map classes (agent, occupied, free, unknown) with their display colours."""
    return _annotation(MAP_CLASS_NAMES, list(MAP_CLASS_COLORS))


def _format(shape: tuple[int, ...], datatype: str) -> rr.components.ImageFormat:
    height, width = shape
    return rr.components.ImageFormat(width=width, height=height, channel_datatype=datatype)


def _times(steps: np.ndarray, dt: float) -> list[rr.TimeColumn]:
    steps = np.asarray(steps, dtype=np.int64)
    return [
        rr.TimeColumn(STEP, sequence=steps),
        rr.TimeColumn(SIM_TIME, duration=steps * dt),
    ]


def _send_image(
    rec: rr.RecordingStream,
    path: str,
    archetype: type[rr.DepthImage] | type[rr.SegmentationImage],
    frames: np.ndarray,
    times: list[rr.TimeColumn],
) -> None:
    """One image per row: (N, H, W) pixels as (N, bytes) buffer rows (the format is static)."""
    frames = np.ascontiguousarray(frames)
    blobs = frames.reshape(len(frames), -1).view(np.uint8)
    rec.send_columns(path, indexes=times, columns=archetype.columns(buffer=blobs))


def _log_static(rec: rr.RecordingStream, ep: Episode, frame: MapFrame) -> None:
    h, w = ep.depth.shape[1:]
    rec.log(MAP_PLAN, rr.Image(frame.image, draw_order=-10.0), static=True)
    rec.log(MAP_GRID, cell_annotation(), frame.grid_transform(ep.grid_spec), static=True)
    rec.log(
        MAP_GRID,
        rr.SegmentationImage.from_fields(
            format=_format(ep.grid_spec.shape, "U8"), opacity=1.0, draw_order=-5.0
        ),
        static=True,
    )
    rec.log(
        MAP_TRAJECTORY,
        rr.LineStrips2D.from_fields(colors=[(220, 40, 40)], radii=[1.5], draw_order=5.0),
        static=True,
    )
    rec.log(
        MAP_DRONE,
        rr.Points2D.from_fields(colors=[(220, 40, 40)], radii=[5.0], draw_order=10.0),
        static=True,
    )
    rec.log(
        MAP_HEADING,
        rr.Arrows2D.from_fields(colors=[(220, 40, 40)], radii=[2.0], draw_order=10.0),
        static=True,
    )
    rec.log(
        CAMERA_DEPTH,
        rr.DepthImage.from_fields(
            format=_format((h, w), "F32"),
            meter=1.0,
            depth_range=(0.0, DEFAULT_CAMERA.max_range),
            colormap="turbo",
        ),
        static=True,
    )
    rec.log(CAMERA_SEMANTIC, semantic_annotation(), static=True)
    rec.log(
        CAMERA_SEMANTIC, rr.SegmentationImage.from_fields(format=_format((h, w), "U8")), static=True
    )
    rec.log(EGOCENTRIC, map_class_annotation(), static=True)
    rec.log(
        EGOCENTRIC,
        rr.SegmentationImage.from_fields(format=_format(ep.occupancy.shape[1:], "U8")),
        static=True,
    )
    for path, name in (
        (PLOT_FORWARD, "forward"),
        (PLOT_YAW_RATE, "yaw rate"),
        (PLOT_REWARD, "reward"),
        (PLOT_COVERAGE, "coverage"),
    ):
        rec.log(path, rr.SeriesLines(names=name), static=True)


def log_episode(rec: rr.RecordingStream, ep: Episode, px_per_m: float = MAP_PX_PER_M) -> None:
    """Log ``ep`` into ``rec``: static layers, then one ``send_columns`` per entity."""
    frame = MapFrame.for_plan(ep.plan, px_per_m)
    _log_static(rec, ep, frame)
    n, a = ep.num_states, len(ep.actions)
    states = _times(np.arange(n), ep.dt)
    acted = _times(np.arange(a), ep.dt)

    _send_image(
        rec, MAP_GRID, rr.SegmentationImage, ep.grids[:, ::-1], _times(ep.grid_steps, ep.dt)
    )
    xy = frame.pixels(ep.pose[:, :2])
    yaw = np.asarray(ep.pose[:, 3], dtype=np.float64)
    heading = (_HEADING_PX * np.stack([np.cos(yaw), -np.sin(yaw)], axis=1)).astype(np.float32)
    rec.send_columns(MAP_DRONE, indexes=states, columns=rr.Points2D.columns(positions=xy))
    rec.send_columns(
        MAP_HEADING, indexes=states, columns=rr.Arrows2D.columns(origins=xy, vectors=heading)
    )
    if n > 1:  # segment k joins the positions of steps k-1 and k
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        rec.send_columns(
            MAP_TRAJECTORY,
            indexes=_times(np.arange(1, n), ep.dt),
            columns=rr.LineStrips2D.columns(strips=segments),
        )
    _send_image(rec, CAMERA_DEPTH, rr.DepthImage, ep.depth.astype(np.float32, copy=False), states)
    _send_image(
        rec, CAMERA_SEMANTIC, rr.SegmentationImage, ep.semantic.astype(np.uint8, copy=False), states
    )
    _send_image(
        rec, EGOCENTRIC, rr.SegmentationImage, ep.occupancy.astype(np.uint8, copy=False), states
    )
    rec.send_columns(PLOT_COVERAGE, indexes=states, columns=rr.Scalars.columns(scalars=ep.coverage))
    if a:
        actions = np.asarray(ep.actions, dtype=np.float64)
        rec.send_columns(
            PLOT_FORWARD, indexes=acted, columns=rr.Scalars.columns(scalars=actions[:, 0])
        )
        rec.send_columns(
            PLOT_YAW_RATE, indexes=acted, columns=rr.Scalars.columns(scalars=actions[:, 1])
        )
        rec.send_columns(PLOT_REWARD, indexes=acted, columns=rr.Scalars.columns(scalars=ep.rewards))
    if ep.events:
        rec.send_columns(
            EVENTS,
            indexes=_times(np.array([e.step for e in ep.events]), ep.dt),
            columns=rr.TextLog.columns(
                text=[e.text for e in ep.events], level=[e.level for e in ep.events]
            ),
        )
