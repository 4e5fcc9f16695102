"""Probe: memoryless scripted pilots whose actions depend on what a policy sees (docs/dagger.md).

Usage: ``python scripts/probe_memoryless_pilots.py --pilot=window [--workers 2]``. Flies 12
episodes (2 random spawns on each training floor, starts 0 and 31 of each test floor) and
prints coverage, collision, time and the share of steps with forward = 0 for each, then the
means. The pilots keep no state between steps, so a policy of the same observation could copy
them exactly (``crop``, ``wall``) or up to the crop's rotation and resampling (``window``):

- ``crop``: frontier viewpoints planned on the 64 x 64 egocentric crop; it turns in place to
  face a frontier whose viewpoint it stands on;
- ``wall``: follows the wall on its left (crop) and turns right at walls ahead (depth line);
- ``window``: frontier viewpoints planned on the drone's world grid inside the 4.5 m disk the
  crop always contains, priced by path cost only, at least 0.5 m away; the wall follower when
  none is reachable.

An experiment, not a library pilot: docs/dagger.md holds its results and what they lack.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp

import cv2
import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.following import depth_line_speed_cap
from uav_lerobot.experts.planning import (
    CostProfile,
    clearance_map,
    descend,
    planning_states,
    step_costs,
    unknown_directions,
    viewpoints,
    wavefront,
)
from uav_lerobot.mapping.cells import CellState, MapClass
from uav_lerobot.sim.controllers import wrap_angle

CROP_CELL = 0.15  # m, the egocentric crop's cell
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)
_SQUARE = np.ones((3, 3), dtype=np.uint8)
_CROP_TO_STATE = np.zeros(4, dtype=np.uint8)
_CROP_TO_STATE[MapClass.AGENT] = CellState.FREE
_CROP_TO_STATE[MapClass.OCCUPIED] = CellState.OCCUPIED
_CROP_TO_STATE[MapClass.FREE] = CellState.FREE
_CROP_TO_STATE[MapClass.UNKNOWN] = CellState.UNKNOWN


def _speed_cap(env: ExploreEnv) -> float:
    """The frontier expert's depth-line cap for the drone's 0.55 m body."""
    scan = env.last_line_scan
    azimuths = env.runtime.camera.line_azimuths
    return depth_line_speed_cap(
        scan.depth, scan.ranges, azimuths, 0.275, 0.275, 0.03, 0.10, 0.8, 1.0
    )


def _frontier_cells(states: np.ndarray, unseeable: np.ndarray, min_cells: int = 3) -> np.ndarray:
    """``(n, 2)`` FREE cells next to an UNKNOWN cell that is neither ``unseeable`` nor beside an
    OCCUPIED one, in 8-connected clusters of at least ``min_cells``."""
    occupied = (states == CellState.OCCUPIED).view(np.uint8)
    open_unknown = (states == CellState.UNKNOWN) & ~unseeable
    open_unknown &= ~cv2.dilate(occupied, _SQUARE).view(bool)
    frontier = (states == CellState.FREE) & cv2.dilate(open_unknown.view(np.uint8), _CROSS).view(
        bool
    )
    if frontier.any():
        _, labels, stats, _ = cv2.connectedComponentsWithStats(
            frontier.view(np.uint8), connectivity=8
        )
        big = stats[:, cv2.CC_STAT_AREA] >= min_cells
        big[0] = False
        frontier = big[labels]
    return np.argwhere(frontier)


def _plan(
    states: np.ndarray,
    start: tuple[int, int],
    resolution: float,
    profile: CostProfile,
    unseeable: np.ndarray | None = None,
):
    """Costs, least-cost field from ``start``, clearance, frontier cells and their viewpoints
    (price, cell); UNKNOWN cells in ``unseeable`` make no frontier."""
    states = planning_states(states)
    clear = clearance_map(states != CellState.FREE, resolution)
    costs = step_costs(clear, profile, resolution)
    field = wavefront(costs, start)
    cells = _frontier_cells(states, np.zeros_like(states, bool) if unseeable is None else unseeable)
    if not cells.size:
        return costs, field, clear, cells, np.zeros(0), np.zeros((0, 2), dtype=int)
    free = states == CellState.FREE
    price, view = viewpoints(
        field,
        free,
        np.isfinite(field),
        cells,
        unknown_directions(states, cells),
        int(1.5 / resolution),
        (-0.5, 0.0, 0.5),
        resolution / profile.speed,
    )
    return costs, field, clear, cells, price, view


class WallFollower:
    """Keeps the nearest wall on its left at ``distance`` m; turns right in place at walls ahead."""

    def __init__(self, distance: float = 0.6, gain: float = 1.5, window: float = 0.5) -> None:
        self.distance, self.gain, self.window = distance, gain, window
        n, centre = 64, 31.5
        rows, cols = np.mgrid[0:n, 0:n]
        self._forward = (centre - rows) * CROP_CELL
        self._left = (centre - cols) * CROP_CELL

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` from the crop and the depth line."""
        occupied = obs["occupancy"] == MapClass.OCCUPIED
        depth = obs["depth_line"]
        ahead = float(depth[22:42].min())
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


class CropFrontierPilot:
    """Frontier viewpoints planned on the egocentric crop alone."""

    def __init__(self, bearing_weight: float = 1.0, reach: float = 0.3) -> None:
        self.profile = CostProfile()
        self.bearing_weight, self.reach = bearing_weight, reach

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` from the crop and the depth line."""
        crop = obs["occupancy"]
        n = crop.shape[0]
        centre = (n - 1) / 2
        start = (n // 2, n // 2)
        costs, field, clear, cells, price, view = _plan(
            _CROP_TO_STATE[crop], start, CROP_CELL, self.profile
        )
        ok = np.isfinite(price)
        if not ok.any():
            return np.array([0.0, 1.0], np.float32)
        bearing = np.abs(np.arctan2(centre - cells[:, 1], centre - cells[:, 0]))
        i = int(np.argmin(np.where(ok, price + self.bearing_weight * bearing, np.inf)))
        if math.hypot(*(view[i] - centre)) * CROP_CELL <= self.reach:  # face the frontier
            cy, cx = cells[i]
            return np.array(
                [0.0, np.clip(2.0 * math.atan2(centre - cx, centre - cy), -1, 1)], np.float32
            )
        path = np.array(descend(field, costs, tuple(view[i]), np.isfinite(costs))[::-1], float)
        forward, left = (centre - path[:, 0]) * CROP_CELL, (centre - path[:, 1]) * CROP_CELL
        far = np.flatnonzero(np.hypot(forward, left) >= 0.9)
        j = far[0] if far.size else len(path) - 1
        error = math.atan2(left[j], forward[j])
        speed = max(0.0, 1.0 - abs(error) / 1.2)
        if float(clear[start]) < 0.5:
            speed = min(speed, 0.5)
        return np.array([min(speed, _speed_cap(env)), np.clip(2.0 * error, -1, 1)], np.float32)


class WindowFrontierPilot:
    """Frontier viewpoints planned on the world grid inside the crop's disk, by path price."""

    def __init__(
        self, radius: float = 4.5, min_view: float = 0.5, narrow: float = 0.55, tie: float = 0.0
    ) -> None:
        self.profile = CostProfile()
        self.radius, self.min_view, self.narrow = radius, min_view, narrow
        self.tie = tie  # s: of the viewpoints this close to the cheapest, take the one ahead
        self.wall = WallFollower()

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` from the map around the drone and the depth line."""
        grid = env.runtime.grid
        spec, res = grid.spec, grid.spec.resolution
        x, y, _, yaw = env.runtime.world.pose
        iy, ix = (int(v) for v in spec.world_to_cell(x, y))
        r = int(self.radius / res)
        y0, x0 = max(iy - r, 0), max(ix - r, 0)
        window = grid.states[y0 : iy + r + 1, x0 : ix + r + 1].copy()
        rows, cols = np.mgrid[0 : window.shape[0], 0 : window.shape[1]]
        outside = (rows + y0 - iy) ** 2 + (cols + x0 - ix) ** 2 > r * r
        window[outside] = CellState.UNKNOWN
        start = (iy - y0, ix - x0)
        costs, field, clear, cells, price, view = _plan(window, start, res, self.profile, outside)
        if cells.size:
            distance = np.hypot(view[:, 0] - start[0], view[:, 1] - start[1]) * res
            score = np.where(np.isfinite(price) & (distance >= self.min_view), price, np.inf)
            i = int(np.argmin(score))
            if math.isfinite(score[i]) and self.tie > 0:
                near = np.flatnonzero(score <= score[i] + self.tie)
                bearing = np.abs(
                    np.arctan2(view[near, 0] - start[0], view[near, 1] - start[1]) - yaw
                )
                bearing = np.minimum(bearing % (2 * np.pi), -bearing % (2 * np.pi))
                i = int(near[int(np.argmin(bearing))])
            if math.isfinite(score[i]):
                path = np.array(
                    descend(field, costs, tuple(view[i]), np.isfinite(costs))[::-1], float
                )
                px = (path[:, 1] + x0 + 0.5) * res + spec.origin[0]
                py = (path[:, 0] + y0 + 0.5) * res + spec.origin[1]
                narrow = float(clear[start]) < self.narrow
                far = np.flatnonzero(np.hypot(px - x, py - y) >= (0.35 if narrow else 0.6))
                j = far[0] if far.size else len(path) - 1
                error = wrap_angle(math.atan2(py[j] - y, px[j] - x) - yaw)
                speed = max(0.0, 1.0 - abs(error) / (0.25 if narrow else 1.0))
                if narrow:
                    speed = min(speed, 0.5)
                yaw_rate = float(np.clip(2.0 * error, -1, 1))
                return np.array([min(speed, _speed_cap(env)), yaw_rate], np.float32)
        return self.wall.act(env, obs)


PILOTS = {"crop": CropFrontierPilot, "wall": WallFollower, "window": WindowFrontierPilot}


def fly(
    job: tuple[str, str, int | str, int, float],
) -> tuple[str, int | str, float, bool, float, float]:
    """One episode of ``pilot`` on ``scene`` from ``spawn``: (scene, spawn, coverage %,
    collided, time s, share of steps with forward = 0)."""
    pilot_name, scene, spawn, seed, tie = job
    env = ExploreEnv(scene=scene, observations="O4", spawn=spawn)
    obs, info = env.reset(seed=seed)
    pilot = WindowFrontierPilot(tie=tie) if pilot_name == "window" else PILOTS[pilot_name]()
    steps = stops = 0
    while True:
        action = pilot.act(env, obs)
        steps += 1
        stops += action[0] == 0.0
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return (
        scene,
        spawn,
        100 * info["coverage"],
        bool(info["collided"]),
        info["time_s"],
        stops / steps,
    )


def main() -> None:
    """Fly the 12 episodes with the chosen pilot and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pilot", choices=sorted(PILOTS), default="window")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--tie",
        type=float,
        default=0.0,
        help="window: among viewpoints within this many seconds of the cheapest, take the one "
        "most nearly ahead (0: the cheapest)",
    )
    args = parser.parse_args()
    jobs = [
        (args.pilot, f"train_{k}", "train", 1000 + i, args.tie) for k in (1, 2, 3) for i in range(2)
    ]
    jobs += [(args.pilot, f"test_{s}", start, 0, args.tie) for s in "ABC" for start in (0, 31)]
    with mp.Pool(args.workers) as pool:
        results = pool.map(fly, jobs)
    for scene, spawn, coverage, collided, time_s, stops in results:
        print(
            f"{scene:8s} {spawn!s:6s} coverage {coverage:5.1f} %  collided {collided!s:5s} "
            f"time {time_s:6.0f} s  forward = 0 on {100 * stops:3.0f} % of the steps"
        )
    coverage = [r[2] for r in results]
    print(
        f"{args.pilot}: mean coverage {np.mean(coverage):.1f} %, "
        f"success {sum(c >= 80 for c in coverage)} / {len(results)}, "
        f"collisions {sum(r[3] for r in results)} / {len(results)}"
    )


if __name__ == "__main__":
    main()
