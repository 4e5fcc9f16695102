"""Path following with the policy's own actions, and the two safety layers.

* :func:`pursue` turns a planned path into ``(forward, yaw_rate)``: pure pursuit of a look-ahead
  point, turning in place when the heading error is large, slower in narrow passages.
* :func:`depth_line_speed_cap` limits the forward speed from the live depth line (the obstacle
  straight ahead, within the drone's width).
* :class:`FootprintGuard` predicts the drone's square footprint over the next policy step for a
  few fallback actions and keeps the first that does not bring it closer than a margin to any
  obstacle cell of the map (OCCUPIED, or UNKNOWN where the drone has not been), conservatively.

Actions are normalised like a policy's: forward in [0, 1] (of the max speed), yaw rate in
[-1, 1] (of the max yaw rate, positive = counter-clockwise).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.controllers import unicycle_arc, wrap_angle

_OCCUPIED, _UNKNOWN = int(CellState.OCCUPIED), int(CellState.UNKNOWN)

#: A further test an action must pass in :meth:`FootprintGuard.filter` and
#: :meth:`FootprintGuard.escape` (e.g. the shield's room to turn), besides keeping its gap.
ActionTest = Callable[[tuple[float, float]], bool]


#: Moves tried by :meth:`FootprintGuard.escape`: slow arcs, straight lines, turns in place.
_ESCAPES = tuple((f, t) for f in (0.3, 0.15) for t in (-0.5, -0.25, 0.0, 0.25, 0.5)) + (
    (0.0, 1.0),
    (0.0, -1.0),
)


@dataclass(frozen=True)
class FollowerConfig:
    """Gains and limits of :func:`pursue` (m, rad, normalised speeds)."""

    lookahead: float = 0.6
    yaw_gain: float = 2.0  # rad/s of yaw rate per rad of heading error
    max_forward: float = 1.0
    stop_heading: float = 0.6  # forward speed reaches 0 at this heading error
    narrow_clearance: float = 0.55  # below this clearance the passage counts as narrow
    narrow_forward: float = 0.5
    narrow_stop_heading: float = 0.25
    narrow_lookahead: float = 0.35


@dataclass
class PathTracker:
    """A path in world coordinates (``(n, 2)``, start first) and the progress along it."""

    points: np.ndarray
    index: int = 0

    def advance(self, x: float, y: float, window: int = 20) -> float:
        """Move ``index`` to the nearest of the next ``window`` points; return the distance
        from ``(x, y)`` to the path's end."""
        hi = min(self.index + window, len(self.points))
        seg = self.points[self.index : hi]
        d2 = (seg[:, 0] - x) ** 2 + (seg[:, 1] - y) ** 2
        self.index += int(np.argmin(d2))
        end = self.points[-1]
        return math.hypot(end[0] - x, end[1] - y)

    def lookahead_point(self, x: float, y: float, distance: float) -> tuple[float, float]:
        """The first point after ``index`` at least ``distance`` from ``(x, y)``, else the end."""
        rest = self.points[self.index :]
        d2 = (rest[:, 0] - x) ** 2 + (rest[:, 1] - y) ** 2
        far = np.flatnonzero(d2 >= distance * distance)
        p = rest[far[0]] if far.size else rest[-1]
        return float(p[0]), float(p[1])


def heading_error(x: float, y: float, yaw: float, tx: float, ty: float) -> float:
    """Signed angle (rad, counter-clockwise positive) from the heading to the point ``(tx, ty)``."""
    return wrap_angle(math.atan2(ty - y, tx - x) - yaw)


def turn_command(error: float, gain: float, max_yaw_rate: float) -> float:
    """Normalised yaw rate turning by ``error`` (rad) with a proportional ``gain``."""
    return float(np.clip(gain * error / max_yaw_rate, -1.0, 1.0))


def pursue(
    tracker: PathTracker,
    pose: tuple[float, float, float],
    clearance: float,
    config: FollowerConfig,
    max_yaw_rate: float,
) -> tuple[float, float]:
    """``(forward, yaw_rate)`` towards the look-ahead point of ``tracker`` from ``pose``
    ``(x, y, yaw)``; ``clearance`` (m) at the drone selects the narrow-passage limits."""
    x, y, yaw = pose
    narrow = clearance < config.narrow_clearance
    lookahead = config.narrow_lookahead if narrow else config.lookahead
    tx, ty = tracker.lookahead_point(x, y, lookahead)
    error = heading_error(x, y, yaw, tx, ty)
    stop = config.narrow_stop_heading if narrow else config.stop_heading
    top = min(config.max_forward, config.narrow_forward) if narrow else config.max_forward
    forward = top * max(0.0, 1.0 - abs(error) / stop)
    return forward, turn_command(error, config.yaw_gain, max_yaw_rate)


def depth_line_speed_cap(
    depth: np.ndarray,
    ranges: np.ndarray,
    azimuths: np.ndarray,
    half_width: float,
    half_length: float,
    lane_margin: float,
    stop_margin: float,
    reaction_time: float,
    max_speed: float,
) -> float:
    """Normalised forward speed at which the obstacle ahead on the depth line is reached in
    ``reaction_time`` s with ``stop_margin`` m to spare (1.0 when nothing is in the lane).

    The lane is the strip ``|lateral| <= half_width + lane_margin`` in front of the drone;
    ``depth`` is the forward (z-) distance of each ray, ``ranges`` its Euclidean range.
    """
    lateral = np.abs(ranges * np.sin(azimuths))
    in_lane = lateral <= half_width + lane_margin
    if not in_lane.any():
        return 1.0
    ahead = float(depth[in_lane].min()) - half_length - stop_margin
    return float(np.clip(ahead / reaction_time / max_speed, 0.0, 1.0))


class FootprintGuard:
    """Vetoes actions whose next policy step brings the footprint too close to the map's walls.

    The footprint is the drone's ``half_size`` rectangle; each OCCUPIED cell is replaced by the
    disk around its square (radius ``res / sqrt 2``), so the gap computed between the rectangle
    and the disks (negative on overlap) never exceeds the true gap to a surface in those cells.
    An action is accepted when the gap at the step's midpoint and end is at least
    ``min(margin, gap now)``: never closer than ``margin``, and when already closer, never closer
    than now.
    """

    def __init__(
        self,
        spec: GridSpec,
        half_size: tuple[float, float],
        margin: float,
        dt: float,
        max_forward_speed: float,
        max_yaw_rate: float,
        window: float = 1.2,
    ) -> None:
        self.spec = spec
        self.half_size = half_size
        self.margin = margin
        self.dt = dt
        self.max_forward_speed = max_forward_speed
        self.max_yaw_rate = max_yaw_rate
        self._radius = math.ceil(window / spec.resolution)
        #: Cells known to be free without having been seen: where the drone's body has been.
        self.known_free = np.zeros(spec.shape, dtype=bool)
        self._cell_radius = spec.resolution / math.sqrt(2.0)

    def nearby_obstacles(
        self, states: np.ndarray, x: float, y: float, window: float | None = None
    ) -> np.ndarray:
        """``(k, 2)`` world centres of the obstacle cells within the window around ``(x, y)``
        (the guard's, or ``window`` m): OCCUPIED cells, and UNKNOWN cells outside
        :attr:`known_free` (the drone never turns into space it has not seen)."""
        spec = self.spec
        r = self._radius if window is None else math.ceil(window / spec.resolution)
        iy, ix = spec.world_to_cell(x, y)
        iy, ix = int(iy), int(ix)
        rows = slice(max(iy - r, 0), iy + r + 1)
        cols = slice(max(ix - r, 0), ix + r + 1)
        win = states[rows, cols]
        blocked = (win == _OCCUPIED) | ((win == _UNKNOWN) & ~self.known_free[rows, cols])
        ry, rx = np.nonzero(blocked)
        y0, x0 = rows.start, cols.start
        wx, wy = spec.cell_to_world(ry + y0, rx + x0)
        return np.stack((wx, wy), axis=1)

    def clearance(self, points: np.ndarray, x: float, y: float, yaw: float) -> float:
        """Conservative gap (m) between the footprint at ``(x, y, yaw)`` and the cells at
        ``points`` (``inf`` without points)."""
        return float(self.clearances(points, [(x, y, yaw)])[0])

    def clearances(
        self, points: np.ndarray, poses: Sequence[tuple[float, float, float]]
    ) -> np.ndarray:
        """:meth:`clearance` at each of ``poses`` ``(x, y, yaw)``, as one ``(len(poses),)``
        array computed in one pass over the points."""
        if points.shape[0] == 0:
            return np.full(len(poses), math.inf)
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        c = np.array([math.cos(a) for a in p[:, 2]])[:, None]
        s = np.array([math.sin(a) for a in p[:, 2]])[:, None]
        dx, dy = points[None, :, 0] - p[:, 0:1], points[None, :, 1] - p[:, 1:2]
        ex = np.abs(dx * c + dy * s) - self.half_size[0]
        ey = np.abs(dy * c - dx * s) - self.half_size[1]
        outside = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
        signed = outside + np.minimum(np.maximum(ex, ey), 0.0)
        return signed.min(axis=1) - self._cell_radius

    def turning_rooms(self, points: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """Conservative gap (m) between the disk the footprint sweeps turning in place (its
        bounding circle) at each of ``centres`` ``(n, 2)`` and the cells at ``points``: where it
        is >= 0 the drone can turn to any heading without touching them."""
        centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        if points.shape[0] == 0:
            return np.full(len(centres), math.inf)
        d = np.hypot(points[None, :, 0] - centres[:, 0:1], points[None, :, 1] - centres[:, 1:2])
        return d.min(axis=1) - math.hypot(*self.half_size) - self._cell_radius

    def step_end(
        self, pose: tuple[float, float, float], action: tuple[float, float]
    ) -> tuple[float, float, float]:
        """The pose one policy step of ``action`` leads to from ``pose``."""
        v = action[0] * self.max_forward_speed
        return unicycle_arc(*pose, v, action[1] * self.max_yaw_rate, self.dt)

    def step_clearance(
        self, points: np.ndarray, pose: tuple[float, float, float], action: tuple[float, float]
    ) -> float:
        """The lesser clearance at the midpoint and the end of one step of ``action``."""
        x, y, yaw = pose
        v = action[0] * self.max_forward_speed
        w = action[1] * self.max_yaw_rate
        mid = unicycle_arc(x, y, yaw, v, w, self.dt / 2)
        end = unicycle_arc(x, y, yaw, v, w, self.dt)
        return float(self.clearances(points, [mid, end]).min())

    def mark_free(self, x: float, y: float, radius: float) -> None:
        """Record the disk of ``radius`` (m) around ``(x, y)`` as free space."""
        spec = self.spec
        gx = (x - spec.origin[0]) / spec.resolution - 0.5
        gy = (y - spec.origin[1]) / spec.resolution - 0.5
        mask = self.known_free.view(np.uint8)
        shift = 4  # cv2.circle takes fixed-point centres and radii with this many fractional bits
        centre = (round(gx * (1 << shift)), round(gy * (1 << shift)))
        cv2.circle(mask, centre, round(radius / spec.resolution * (1 << shift)), 1, -1, shift=shift)

    def escape(
        self,
        states: np.ndarray,
        pose: tuple[float, float, float],
        horizon: int = 4,
        shorter: bool = False,
        allowed: ActionTest | None = None,
    ) -> tuple[float, float] | None:
        """For when :meth:`filter` holds the drone still (typically no room to turn): the
        slow move that, held for ``horizon`` steps, ends with its centre farthest from the
        obstacles (room to turn) while its conservative gap never drops below zero, so it may
        squeeze past a corner. Turning in place only if no move forward is possible; None if
        every move touches something. With ``shorter``, when no move stays clear that long, the
        best one over half as many steps, and so on down to one step (all from one pass over
        the obstacles: a shorter horizon's arcs are the first poses of the longer ones). Moves
        that fail ``allowed`` are never taken."""
        x, y, yaw = pose
        points = self.nearby_obstacles(states, x, y)
        times = [k * self.dt / 2 for k in range(1, 2 * horizon + 1)]
        arcs = np.array(
            [
                [
                    unicycle_arc(x, y, yaw, f * self.max_forward_speed, t * self.max_yaw_rate, tk)
                    for tk in times
                ]
                for f, t in _ESCAPES
            ]
        )
        gaps = self.clearances(points, arcs.reshape(-1, 3)).reshape(len(_ESCAPES), -1)
        while horizon >= 1:
            ends = arcs[:, 2 * horizon - 1, :2]
            move = self._best_escape(points, ends, gaps[:, : 2 * horizon], allowed)
            if move is not None or not shorter:
                return move
            horizon //= 2
        return None

    @staticmethod
    def _best_escape(
        points: np.ndarray, ends: np.ndarray, gaps: np.ndarray, allowed: ActionTest | None
    ) -> tuple[float, float] | None:
        """The :meth:`escape` move among :data:`_ESCAPES` that ``allowed`` accepts, given each
        one's end point ``(m, 2)`` and its gaps along the way ``(m, n)``."""
        if points.shape[0] == 0:
            rooms = np.full(len(ends), math.inf)
        else:
            rooms = np.hypot(
                points[None, :, 0] - ends[:, 0:1], points[None, :, 1] - ends[:, 1:2]
            ).min(axis=1)
        best, best_score = None, (-math.inf, -math.inf)
        for (forward, turn), room, gap in zip(_ESCAPES, rooms, gaps, strict=True):
            if gap.min() < 0.0:
                continue
            score = (float(forward > 0.0), float(room) if forward > 0.0 else float(gap[-1]))
            if score > best_score and (allowed is None or allowed((forward, turn))):
                best, best_score = (forward, turn), score
        return best

    def filter(
        self,
        states: np.ndarray,
        pose: tuple[float, float, float],
        action: tuple[float, float],
        allowed: ActionTest | None = None,
    ) -> tuple[float, float]:
        """``action`` if it is safe, else the first safe fallback: slower, then without the
        turn, then still (which never gets closer). One pass over the obstacles scores the
        current pose and every fallback's midpoint and end. With ``allowed``, a candidate must
        pass it too (standing still always does)."""
        x, y, yaw = pose
        points = self.nearby_obstacles(states, x, y)
        if points.shape[0] == 0 and allowed is None:
            return action
        forward, turn = action
        candidates = (
            (forward, turn),
            (0.5 * forward, turn),
            (0.25 * forward, turn),
            (0.0, turn),
            (0.5 * forward, 0.0),
            (0.25 * forward, 0.0),
        )
        poses = [pose]
        for f, t in candidates:
            v, w = f * self.max_forward_speed, t * self.max_yaw_rate
            poses += [
                unicycle_arc(x, y, yaw, v, w, self.dt / 2),
                unicycle_arc(x, y, yaw, v, w, self.dt),
            ]
        gaps = self.clearances(points, poses)
        needed = min(self.margin, float(gaps[0])) - 1e-6
        steps = gaps[1:].reshape(len(candidates), 2).min(axis=1)
        for cand, gap in zip(candidates, steps, strict=True):
            if gap >= needed and (allowed is None or allowed(cand)):
                return cand
        return (0.0, 0.0)
