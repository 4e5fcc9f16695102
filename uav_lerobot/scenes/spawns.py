"""Spawn poses: the clearance rule, random training spawns and the fixed evaluation starts.

A pose is valid when the drone's bounding circle (:attr:`DroneSpec.circumradius`, ~0.389 m)
stays :data:`SPAWN_CLEARANCE` away from every obstacle standing on the floor: walls (their
faces, the edge line +- half a wall thickness), door jambs, partition walls and *all*
furniture footprints, low furniture included. Door heads and the wall above doorways do not
reach the floor, so door openings stay passable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.schema import FloorPlan, Rect, Space
from uav_lerobot.sim.spec import DEFAULT_DRONE

#: Required gap (m) between the drone's bounding circle and any obstacle at spawn.
SPAWN_CLEARANCE = 0.3
#: Space kinds training spawns are drawn from (never corridors).
SPAWN_SPACE_KINDS = ("room", "open")
_BATCH = 32
_MAX_BATCHES = 512
_EPS = 1e-6


@dataclass(frozen=True)
class _Obstacles:
    """Ground footprints of the standing boxes of a plan, as oriented rectangles."""

    names: tuple[str, ...]
    center: np.ndarray  # (N, 2)
    half: np.ndarray  # (N, 2)
    cos: np.ndarray  # (N,)
    sin: np.ndarray  # (N,)
    spaces: np.ndarray  # (M, 4) space rects x0, y0, x1, y1

    def distance(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (negative inside) from each point of ``xy`` (K, 2) to the nearest
        footprint, and that footprint's index."""
        d = xy[:, None, :] - self.center[None, :, :]
        local_x = np.abs(self.cos * d[..., 0] + self.sin * d[..., 1]) - self.half[:, 0]
        local_y = np.abs(-self.sin * d[..., 0] + self.cos * d[..., 1]) - self.half[:, 1]
        outside = np.hypot(np.maximum(local_x, 0.0), np.maximum(local_y, 0.0))
        inside = np.minimum(np.maximum(local_x, local_y), 0.0)
        signed = outside + inside
        nearest = np.argmin(signed, axis=1)
        return signed[np.arange(len(xy)), nearest], nearest

    def subset(self, keep: np.ndarray) -> _Obstacles:
        """The footprints of indices ``keep`` (the same spaces)."""
        return replace(
            self,
            names=tuple(self.names[i] for i in keep),
            center=self.center[keep],
            half=self.half[keep],
            cos=self.cos[keep],
            sin=self.sin[keep],
        )

    def in_space(self, xy: np.ndarray) -> np.ndarray:
        """Whether each point lies inside (or on the edge of) some space rectangle."""
        s = self.spaces
        x, y = xy[:, 0:1], xy[:, 1:2]
        inside = (s[:, 0] <= x) & (x <= s[:, 2]) & (s[:, 1] <= y) & (y <= s[:, 3])
        return inside.any(axis=1)


@lru_cache(maxsize=64)
def _obstacles(plan: FloorPlan) -> _Obstacles:
    boxes = [b for b in scene_boxes(plan) if abs(b.z_range[0]) < _EPS and b.z_range[1] > _EPS]
    return _Obstacles(
        names=tuple(b.name for b in boxes),
        center=np.array([b.center[:2] for b in boxes], dtype=float).reshape(-1, 2),
        half=np.array([b.half[:2] for b in boxes], dtype=float).reshape(-1, 2),
        cos=np.array([math.cos(b.yaw) for b in boxes], dtype=float),
        sin=np.array([math.sin(b.yaw) for b in boxes], dtype=float),
        spaces=np.array([s.rect.as_list() for s in plan.rooms], dtype=float).reshape(-1, 4),
    )


def required_distance(clearance: float = SPAWN_CLEARANCE) -> float:
    """Minimum distance (m) from the drone centre to any obstacle: circumradius + clearance."""
    return DEFAULT_DRONE.circumradius + clearance


def nearest_obstacle(plan: FloorPlan, x: float, y: float) -> tuple[float, str]:
    """Signed distance (m, negative inside) from ``(x, y)`` to the nearest standing obstacle
    footprint of ``plan``, and the name of its :class:`~uav_lerobot.scenes.geometry.Box`."""
    obs = _obstacles(plan)
    if not obs.names:
        return math.inf, ""
    dist, idx = obs.distance(np.array([[x, y]], dtype=float))
    return float(dist[0]), obs.names[int(idx[0])]


def spawn_clearance_mask(
    plan: FloorPlan, xy: np.ndarray, clearance: float = SPAWN_CLEARANCE
) -> np.ndarray:
    """Vectorised :func:`spawn_clearance_ok` over points ``xy`` of shape (K, 2): a bool (K,)."""
    obs = _obstacles(plan)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ok = obs.in_space(xy)
    if obs.names:
        dist, _ = obs.distance(xy)
        ok &= dist >= required_distance(clearance) - _EPS
    return ok


def spawn_clearance_ok(
    plan: FloorPlan, x: float, y: float, clearance: float = SPAWN_CLEARANCE
) -> bool:
    """Whether the drone centred at ``(x, y)`` is inside a space and at least ``clearance``
    metres (bounding circle to surface) from every wall, door jamb, partition and furniture."""
    return bool(spawn_clearance_mask(plan, np.array([[x, y]]), clearance)[0])


def spawn_spaces(plan: FloorPlan) -> list[Space]:
    """The spaces training spawns are drawn from: rooms and open spaces, never corridors."""
    return [s for s in plan.rooms if s.kind in SPAWN_SPACE_KINDS]


def spawn_area(plan: FloorPlan, space: Space, clearance: float = SPAWN_CLEARANCE) -> Rect | None:
    """The part of ``space`` where the drone lies wholly inside it: the rectangle shrunk by half
    a wall thickness plus :func:`required_distance`, so a spawn never straddles a doorway.
    ``None`` if nothing is left. Furniture and jambs are not subtracted (see the mask)."""
    m = plan.wall_thickness / 2 + required_distance(clearance)
    r = space.rect
    if r.width <= 2 * m or r.height <= 2 * m:
        return None
    return Rect(r.x0 + m, r.y0 + m, r.x1 - m, r.y1 - m)


@dataclass(frozen=True)
class _SpawnRoom:
    """One spawn space: its spawn area and the obstacles that can be too close to it."""

    space: Space
    area: Rect | None
    nearby: _Obstacles | None  # None: nothing standing within reach of the area


class TrainingSpawnSampler:
    """Random training spawns of one plan, with each room's spawn area and nearby obstacles
    precomputed (an env holds one; :func:`sample_training_spawn` is the one-off form).

    Exact: an obstacle is left out of a room's check only when its bounding circle is farther
    than :func:`required_distance` from the room's whole spawn area, so it could never reject a
    candidate. Candidates are tested a few at a time, first to last, and the first clear one is
    taken, as a whole-batch test would; the random draws are the same either way.
    """

    _FIRST = 4  # candidates tested before the rest of the batch (most rooms accept the first)

    def __init__(self, plan: FloorPlan) -> None:
        self.plan = plan
        obstacles = _obstacles(plan)
        reach = required_distance()
        self._rooms: list[_SpawnRoom] = []
        for space in spawn_spaces(plan):
            area = spawn_area(plan, space)
            nearby = None
            if area is not None and obstacles.names:
                lo, hi = np.array([area.x0, area.y0]), np.array([area.x1, area.y1])
                gap = np.linalg.norm(
                    np.maximum(np.maximum(lo - obstacles.center, 0.0), obstacles.center - hi),
                    axis=1,
                )
                keep = np.flatnonzero(gap - np.linalg.norm(obstacles.half, axis=1) < reach + 0.01)
                if keep.size:
                    nearby = obstacles.subset(keep)
            self._rooms.append(_SpawnRoom(space, area, nearby))
        self._min_distance = reach - _EPS

    def _first_clear(self, room: _SpawnRoom, xy: np.ndarray) -> int:
        """Index of the first candidate of ``xy`` clear of every obstacle, or -1."""
        if room.nearby is None:
            return 0
        for chunk in (slice(0, self._FIRST), slice(self._FIRST, None)):
            dist, _ = room.nearby.distance(xy[chunk])
            valid = np.flatnonzero(dist >= self._min_distance)
            if valid.size:
                return int(valid[0]) + (chunk.start or 0)
        return -1

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A random training spawn ``(x, y, yaw)``: a uniformly chosen room (never a corridor),
        a uniformly random valid position wholly inside it (:func:`spawn_area` and
        :func:`spawn_clearance_ok`) and a yaw uniform in [-pi, pi).

        Deterministic for a seeded ``rng``. Raises ``ValueError`` when the plan has no room or
        the chosen room has no valid position.
        """
        if not self._rooms:
            raise ValueError(f"scene '{self.plan.name}' has no room or open space to spawn in")
        room = self._rooms[int(rng.integers(len(self._rooms)))]
        r = room.area
        for _ in range(_MAX_BATCHES if r is not None else 0):
            xy = rng.uniform((r.x0, r.y0), (r.x1, r.y1), size=(_BATCH, 2))
            first = self._first_clear(room, xy)
            if first >= 0:
                x, y = xy[first]
                return (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        raise ValueError(
            f"scene '{self.plan.name}': room '{room.space.id}' has no valid spawn area (every "
            f"position is closer than {required_distance():.2f} m to a wall or furniture)"
        )


@lru_cache(maxsize=64)
def _sampler(plan: FloorPlan) -> TrainingSpawnSampler:
    return TrainingSpawnSampler(plan)


def sample_training_spawn(plan: FloorPlan, rng: np.random.Generator) -> tuple[float, float, float]:
    """A random training spawn of ``plan`` (see :meth:`TrainingSpawnSampler.sample`)."""
    return _sampler(plan).sample(rng)


def evaluation_start(plan: FloorPlan, index: int) -> tuple[float, float, float]:
    """Fixed evaluation start ``index`` of ``plan`` as ``(x, y, yaw_rad)``.

    Starts are position-major: ``index = position * n_yaws + yaw``.
    """
    if plan.evaluation_starts is None:
        raise ValueError(f"scene '{plan.name}' has no evaluation starts")
    poses = plan.evaluation_starts.poses()
    if not 0 <= index < len(poses):
        raise ValueError(
            f"scene '{plan.name}': evaluation start {index} out of range (0..{len(poses) - 1})"
        )
    return poses[index]


def evaluation_start_indices(n_total: int, n: int) -> list[int]:
    """``n`` evenly spread, distinct, increasing start indices out of ``n_total`` (deterministic).

    ``n == n_total`` gives every start; the first and last starts are always included.
    """
    if n_total < 1 or not 1 <= n <= n_total:
        raise ValueError(f"cannot pick {n} of {n_total} evaluation starts (need 1 <= n <= total)")
    if n == 1:
        return [0]
    return [int(math.floor(v + 0.5)) for v in np.linspace(0, n_total - 1, n)]
