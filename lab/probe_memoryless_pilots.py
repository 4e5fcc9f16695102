"""Probe: memoryless scripted pilots whose actions depend on what a policy sees (docs/dagger.md).

Usage: ``python lab/probe_memoryless_pilots.py --pilot=window [--workers 2]``. Flies 12
episodes (2 random spawns on each training floor, starts 0 and 31 of each test floor; more with
``--train-spawns`` and ``--starts``) and prints coverage, collision, time and the share of steps
with forward = 0 for each, then the means. The pilots keep no state between steps, so a policy
of the same observation could copy them exactly (``crop``, ``wall``) or up to the crop's
rotation and resampling (``window``, ``window_frontier``):

- ``crop``: frontier viewpoints planned on the 64 x 64 egocentric crop; it turns in place to
  face a frontier whose viewpoint it stands on;
- ``wall``: follows the wall on its left (crop) and turns right at walls ahead (depth line);
- ``window``: frontier viewpoints planned on the drone's world grid inside the 4.5 m disk the
  crop always contains, priced by path cost only, at least 0.5 m away; the wall follower when
  none is reachable;
- ``window_frontier``: the library's memoryless pilot (``uav_lerobot/experts/window.py``),
  which adds a simulated scan to decide when to turn and look, and a clear-line
  test for viewpoints.

The first four are experiments; docs/dagger.md holds their results and what they lack.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp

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
from uav_lerobot.experts.window import CROP_CELL, WallFollower, frontier_cells
from uav_lerobot.experts.window import WindowFrontierPilot as LibraryWindowPilot
from uav_lerobot.mapping.cells import CellState, MapClass
from uav_lerobot.sim.controllers import wrap_angle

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
    cells = frontier_cells(states, np.zeros_like(states, bool) if unseeable is None else unseeable)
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


class WallPilot:
    """The library's wall follower (it reads the observation only)."""

    def __init__(self) -> None:
        self.wall = WallFollower()

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(forward, yaw rate)`` from the crop and the depth line."""
        return self.wall.act(obs)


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
        return self.wall.act(obs)


PILOTS = {
    "crop": CropFrontierPilot,
    "wall": WallPilot,
    "window": WindowFrontierPilot,
    "window_frontier": LibraryWindowPilot,
}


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
    """Fly the episodes with the chosen pilot and print the figures."""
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
    parser.add_argument(
        "--train-spawns", type=int, default=2, help="random spawns per training floor"
    )
    parser.add_argument("--starts", default="0,31", help="comma-separated test-floor starts")
    args = parser.parse_args()
    starts = [int(s) for s in args.starts.split(",")]
    jobs = [
        (args.pilot, f"train_{k}", "train", 1000 + i, args.tie)
        for k in (1, 2, 3)
        for i in range(args.train_spawns)
    ]
    jobs += [(args.pilot, f"test_{s}", start, 0, args.tie) for s in "ABC" for start in starts]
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
