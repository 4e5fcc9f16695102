"""A memoryless frontier pilot: each action is a function of the map around the drone.

The frontier expert (:mod:`uav_lerobot.experts.frontier`) commits to targets and remembers the
ones it gave up, so two states that look alike to a policy can get different labels. This pilot
keeps no state between steps. It reads the drone's world grid only inside the
``radius`` (4.5 m) disk around the drone, which the policy's 9.6 m egocentric crop always
contains, plus the pose and the live depth line, so its labels are a function of what an O4
policy sees (up to the crop's rotation and resampling). Each step (docs/window_pilot.md):

1. **Look.** When the disk holds a frontier: a simulated 360° scan over the disk
   (:func:`sure_gain`), where a ray that meets an UNKNOWN cell before any OCCUPIED one would
   reveal it. If a heading whose camera fan holds at least ``min_gain`` such rays exists and the
   drone has room to turn in place, it turns towards the nearest one (unless it faces it).
2. **Go.** Otherwise it flies to the cheapest frontier viewpoint in the disk (the frontier
   expert's cost profile, wavefront and viewpoint functions), at least ``min_view`` away and
   with a clear straight line from the viewpoint to the unknown cell
   (:func:`segment_clear`), by pure pursuit under the narrow-passage limits and the depth-line
   speed cap.
3. **Wander.** With no such viewpoint it follows the wall on its left (:class:`WallFollower`).
4. **Guard.** The chosen action passes the footprint shield (:mod:`uav_lerobot.experts.shield`,
   the frontier expert's footprint guard on the map around the drone): slowed or held when its
   next step would bring the body too close to a wall, with the guard's escape move when held
   still. Unseen space counts as an obstacle except within the bounding circle plus
   ``free_margin``, a disk around the current position, so the guard has no memory either.

On the 180 evaluation starts of test_A..C (``uav-eval --policy=window_frontier``,
docs/results/window_frontier): 74.0 % mean coverage, 70.6 % reach 80 %, no collision (10.6 %
before the guard).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from uav_lerobot.experts.base import ScriptedPilot
from uav_lerobot.experts.following import heading_error
from uav_lerobot.experts.frontier import Sensors, lane_cap, sensors
from uav_lerobot.experts.planning import (
    CostProfile,
    clearance_map,
    descend,
    step_costs,
    unknown_directions,
    viewpoints,
    wavefront,
)
from uav_lerobot.experts.shield import GUARD_MARGIN, FootprintShield, ShieldConfig
from uav_lerobot.mapping.cells import CellState, MapClass
from uav_lerobot.mapping.frontiers import planning_states

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv

_UNKNOWN, _FREE, _OCCUPIED = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)
_SQUARE = np.ones((3, 3), dtype=np.uint8)
CROP_CELL = 0.15  # m: the egocentric crop's cell (the wall follower reads the crop)


@dataclass(frozen=True)
class WindowPilotConfig:
    """Parameters of :class:`WindowFrontierPilot` (metres, radians, seconds, cells)."""

    profile: CostProfile = field(default_factory=CostProfile)
    radius: float = 4.5  # the disk of the world grid the pilot reads
    min_cluster: int = 3  # frontier clusters smaller than this are noise
    view_distance: float = 1.5  # a frontier cell is seen from at most this far ...
    view_angles: tuple[float, ...] = (-0.5, 0.0, 0.5)  # ... along these rays
    min_view: float = 0.5  # viewpoints closer than this are not targets
    candidates: int = 12  # cheapest viewpoints checked for a clear line to their unknown cell
    scan_rays: int = 216  # rays of the simulated 360° scan
    scan_range: float = 3.8  # below the camera's 4 m, so what a ray predicts is within reach
    scan_half_fov: float = 0.8  # half the camera's horizontal aperture (±52°), a little less
    min_gain: int = 6  # rays of the fan that must meet unknown cells to turn for them
    facing: float = 0.2  # a heading this close to the current one counts as faced
    turn_clearance: float = 0.5  # turn in place only with this much room (half-diagonal 0.39)
    narrow_clearance: float = 0.55  # below this the pursuit slows and turns more carefully
    lane_margin: float = 0.03  # depth-line speed cap, as the frontier expert's
    stop_margin: float = 0.10
    reaction_time: float = 0.8
    # the footprint guard (step 4)
    shield: ShieldConfig = field(default_factory=lambda: ShieldConfig(margin=GUARD_MARGIN))


def frontier_cells(states: np.ndarray, unseeable: np.ndarray, min_cluster: int = 3) -> np.ndarray:
    """``(n, 2)`` FREE cells next to an UNKNOWN cell that is neither ``unseeable`` nor beside an
    OCCUPIED one, in 8-connected clusters of at least ``min_cluster`` cells."""
    occupied = (states == _OCCUPIED).view(np.uint8)
    open_unknown = (states == _UNKNOWN) & ~unseeable
    open_unknown &= ~cv2.dilate(occupied, _SQUARE).view(bool)
    frontier = (states == _FREE) & cv2.dilate(open_unknown.view(np.uint8), _CROSS).view(bool)
    if frontier.any():
        _, labels, stats, _ = cv2.connectedComponentsWithStats(
            frontier.view(np.uint8), connectivity=8
        )
        big = stats[:, cv2.CC_STAT_AREA] >= min_cluster
        big[0] = False
        frontier = big[labels]
    return np.argwhere(frontier)


def sure_gain(
    states: np.ndarray,
    blocked: np.ndarray,
    origin: tuple[float, float],
    angles: np.ndarray,
    max_cells: float,
    step: float = 0.5,
) -> np.ndarray:
    """``(len(angles),)`` bool: whether the ray from ``origin`` ``(y, x)`` (cell units, cell
    ``(i, j)`` spans ``[i, i + 1)``) at each angle (rad, from +x towards +y) meets an UNKNOWN
    cell before an OCCUPIED or ``blocked`` one within ``max_cells``: a camera ray along it would
    reveal that cell. Samples every ``step`` cells."""
    k = np.arange(1, int(max_cells / step) + 1) * step
    ys = np.floor(origin[0] + np.sin(angles)[:, None] * k).astype(np.intp)
    xs = np.floor(origin[1] + np.cos(angles)[:, None] * k).astype(np.intp)
    inside = (ys >= 0) & (ys < states.shape[0]) & (xs >= 0) & (xs < states.shape[1])
    np.clip(ys, 0, states.shape[0] - 1, out=ys)
    np.clip(xs, 0, states.shape[1] - 1, out=xs)
    sampled = states[ys, xs]
    stop = (sampled == _OCCUPIED) | ~inside | blocked[ys, xs]
    unknown = (sampled == _UNKNOWN) & ~stop
    first_stop = np.where(stop.any(axis=1), stop.argmax(axis=1), k.size)
    first_unknown = np.where(unknown.any(axis=1), unknown.argmax(axis=1), k.size)
    return first_unknown < first_stop


def segment_clear(
    states: np.ndarray, start: tuple[float, float], ends: np.ndarray, step: float = 0.25
) -> np.ndarray:
    """``(n,)`` bool: whether the straight segment from cell ``start`` to each of the cells
    ``ends`` (``(n, 2)`` ``(iy, ix)``, centre to centre) crosses no OCCUPIED cell before it
    enters the end cell. Samples every ``step`` cells."""
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    d = ends - np.asarray(start, dtype=np.float64)
    length = float(np.hypot(d[:, 0], d[:, 1]).max()) if len(d) else 0.0
    t = np.linspace(0.0, 1.0, int(math.ceil(length / step)) + 1)[None, :]
    ys = np.floor(start[0] + 0.5 + d[:, 0:1] * t).astype(np.intp)
    xs = np.floor(start[1] + 0.5 + d[:, 1:2] * t).astype(np.intp)
    np.clip(ys, 0, states.shape[0] - 1, out=ys)
    np.clip(xs, 0, states.shape[1] - 1, out=xs)
    occupied = states[ys, xs] == _OCCUPIED
    arrived = (ys == ends[:, 0:1].astype(np.intp)) & (xs == ends[:, 1:2].astype(np.intp))
    first = np.where(arrived.any(axis=1), arrived.argmax(axis=1), t.size)
    before = np.arange(t.size)[None, :] < first[:, None]
    return ~(occupied & before).any(axis=1)


class WallFollower:
    """Keeps the nearest wall on its left at ``distance`` m (from the crop); turns right in place
    at walls ahead (from the depth line)."""

    def __init__(self, distance: float = 0.6, gain: float = 1.5, window: float = 0.5) -> None:
        self.distance, self.gain, self.window = distance, gain, window
        rows, cols = np.mgrid[0:64, 0:64]
        self._forward = (31.5 - rows) * CROP_CELL
        self._left = (31.5 - cols) * CROP_CELL

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` from the observation's 64 x 64 crop and depth line."""
        occupied = obs["occupancy"] == MapClass.OCCUPIED
        ahead = float(obs["depth_line"][22:42].min())
        f, lft = self._forward, self._left
        beside = occupied & (lft > 0.2) & (lft < 1.2) & (np.abs(f) < self.window)
        behind = occupied & (lft > 0.0) & (lft < 1.7) & (f > -2.0) & (f <= -self.window)
        speed = max(0.2, min(1.0, ahead - 0.9))
        if ahead < 0.9:
            return np.array([0.0, -1.0], np.float32)
        if beside.any():
            yaw = self.gain * (float(lft[beside].min()) - self.distance)
            return np.array([speed, np.clip(yaw, -1.0, 1.0)], np.float32)
        if behind.any():  # the wall ended: round the corner
            return np.array([0.4, 0.8], np.float32)
        return np.array([speed, 0.0], np.float32)


@dataclass(frozen=True)
class _Window:
    """The disk of the grid around the drone, as a square window with the outside UNKNOWN."""

    states: np.ndarray  # planning states (pin-holes filled)
    outside: np.ndarray  # cells beyond the disk
    start: tuple[int, int]  # the drone's cell
    position: tuple[float, float]  # the drone's exact (y, x), cell units
    offset: tuple[int, int]  # (row, column) of the window's corner in the grid


def _window(s: Sensors, radius: float) -> _Window:
    spec = s.spec
    res = spec.resolution
    x, y, _ = s.pose
    iy, ix = (int(v) for v in spec.world_to_cell(x, y))
    r = int(radius / res)
    y0, x0 = max(iy - r, 0), max(ix - r, 0)
    states = s.states[y0 : iy + r + 1, x0 : ix + r + 1].copy()
    rows, cols = np.mgrid[0 : states.shape[0], 0 : states.shape[1]]
    outside = (rows + y0 - iy) ** 2 + (cols + x0 - ix) ** 2 > r * r
    states[outside] = _UNKNOWN
    position = ((y - spec.origin[1]) / res - y0, (x - spec.origin[0]) / res - x0)
    return _Window(planning_states(states), outside, (iy - y0, ix - x0), position, (y0, x0))


class WindowFrontierPilot(ScriptedPilot):
    """Memoryless frontier exploration on the map inside the crop's disk (module docstring)."""

    kind = "window_frontier"

    def __init__(self, config: WindowPilotConfig | None = None) -> None:
        self.config = config or WindowPilotConfig()
        n = self.config.scan_rays
        self._angles = np.arange(n) * (2 * np.pi / n)
        self._fan = int(round(self.config.scan_half_fov / (2 * np.pi / n)))
        self.wall = WallFollower()
        self.shield = FootprintShield(self.config.shield)

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` for the current map, pose and depth line."""
        s = sensors(env)
        action = self.decide(s)
        return self.guarded(s, self.wall.act(obs) if action is None else action)

    def guarded(self, s: Sensors, action: np.ndarray) -> np.ndarray:
        """``action`` through the pilot's :class:`~uav_lerobot.experts.shield.FootprintShield`
        (the frontier expert's footprint guard on the disk's map, with no memory)."""
        return self.shield.filter(s, action)

    def decide(self, s: Sensors) -> np.ndarray | None:
        """The look or go action (steps 1-2 of the module docstring); None to wander."""
        cfg, res = self.config, s.spec.resolution
        w = _window(s, cfg.radius)
        cells = frontier_cells(w.states, w.outside, cfg.min_cluster)
        if not cells.size:
            return None
        clear = clearance_map(w.states != _FREE, res)
        room = float(clear[w.start])
        if room >= cfg.turn_clearance:
            heading = self._look(w, s.pose[2], res)
            if heading is not None:
                return np.array([0.0, float(np.clip(2.0 * heading, -1, 1))], np.float32)
        costs = step_costs(clear, cfg.profile, res)
        field_ = wavefront(costs, w.start)
        price, view = viewpoints(
            field_,
            w.states == _FREE,
            np.isfinite(field_),
            cells,
            unknown_directions(w.states, cells),
            int(cfg.view_distance / res),
            cfg.view_angles,
            res / cfg.profile.speed,
        )
        goal = self._goal(w, cells, price, view, res)
        if goal is None:
            return None
        path = np.array(descend(field_, costs, goal, np.isfinite(costs))[::-1], dtype=np.float64)
        return self._pursue(s, w, path, room)

    def _look(self, w: _Window, yaw: float, res: float) -> float | None:
        """Heading change (rad) to the nearest camera heading that would reveal ``min_gain``
        rays' unknown cells; None when there is none or it is already faced."""
        cfg = self.config
        gain_rays = sure_gain(
            w.states, w.outside, w.position, self._angles, cfg.scan_range / res
        ).astype(np.float64)
        fan = self._fan
        padded = np.concatenate([gain_rays[-fan:], gain_rays, gain_rays[:fan]])
        gain = np.convolve(padded, np.ones(2 * fan + 1), mode="valid")
        delta = (self._angles - yaw + np.pi) % (2 * np.pi) - np.pi
        worth = gain >= cfg.min_gain
        if not worth.any():
            return None
        k = int(np.argmin(np.where(worth, np.abs(delta), np.inf)))
        return float(delta[k]) if abs(delta[k]) > cfg.facing else None

    def _goal(
        self, w: _Window, cells: np.ndarray, price: np.ndarray, view: np.ndarray, res: float
    ) -> tuple[int, int] | None:
        """The cheapest viewpoint at least ``min_view`` away with a clear line to its frontier
        cell's unknown neighbour."""
        cfg = self.config
        distance = np.hypot(view[:, 0] - w.start[0], view[:, 1] - w.start[1]) * res
        score = np.where(np.isfinite(price) & (distance >= cfg.min_view), price, np.inf)
        unknown = cells + np.round(unknown_directions(w.states, cells)).astype(np.intp)
        for i in np.argsort(score)[: cfg.candidates]:
            if not math.isfinite(score[i]):
                break
            if segment_clear(w.states, tuple(view[i]), unknown[i : i + 1])[0]:
                return int(view[i, 0]), int(view[i, 1])
        return None

    def _pursue(self, s: Sensors, w: _Window, path: np.ndarray, room: float) -> np.ndarray:
        """Pure pursuit along ``path`` (window cells, drone first) under the depth-line cap."""
        cfg, spec = self.config, s.spec
        res = spec.resolution
        x, y, yaw = s.pose
        px = (path[:, 1] + w.offset[1] + 0.5) * res + spec.origin[0]
        py = (path[:, 0] + w.offset[0] + 0.5) * res + spec.origin[1]
        narrow = room < cfg.narrow_clearance
        far = np.flatnonzero(np.hypot(px - x, py - y) >= (0.35 if narrow else 0.6))
        j = far[0] if far.size else len(path) - 1
        error = heading_error(x, y, yaw, float(px[j]), float(py[j]))
        speed = max(0.0, 1.0 - abs(error) / (0.25 if narrow else 1.0))
        if narrow:
            speed = min(speed, 0.5)
        cap = lane_cap(s, cfg.lane_margin, cfg.stop_margin, cfg.reaction_time)
        return np.array([min(speed, cap), float(np.clip(2.0 * error, -1, 1))], np.float32)
