"""Frontier target selection: which frontier cell to look at next, from where, and the path.

:class:`FrontierPlanner` works on the drone's own grid only. One call to
:meth:`FrontierPlanner.plan`:

1. fills pin-holes, blocks every cell that is not FREE (walls and unexplored space), and
   prices cells by their clearance with a
   :class:`~uav_lerobot.experts.planning.CostProfile` (the inflation is the profile's
   ``min_clearance``);
2. lists frontier cells (FREE next to UNKNOWN) of 8-connected clusters of at least
   ``min_cluster`` cells, minus the ``excluded`` ones;
3. grows a :class:`~uav_lerobot.experts.planning.Wavefront` from the drone in doubling rounds;
   after each round every frontier cell gets its cheapest viewpoint with room to turn in place
   (:func:`~uav_lerobot.experts.planning.viewpoints`, ``view_clearance``) and a utility
   ``gain_per_cell * min(cluster size, gain_cap) - (path + view) cost - turn_cost * |bearing|``
   (plus ``keep_bonus`` near the previous target); it stops as soon as no cell beyond the
   wavefront's exact radius could beat the best one, which is exactly the converged choice;
4. returns the best cell, its viewpoint and the path there
   (:func:`~uav_lerobot.experts.planning.descend`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from uav_lerobot.experts.following import PathTracker
from uav_lerobot.experts.planning import (
    CostProfile,
    Wavefront,
    cells_to_world,
    clearance_map,
    descend,
    step_costs,
    unknown_directions,
    viewpoints,
)
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.frontiers import frontier_mask, planning_states
from uav_lerobot.mapping.grid import GridSpec

_FREE, _UNKNOWN = int(CellState.FREE), int(CellState.UNKNOWN)


@dataclass(frozen=True)
class TargetConfig:
    """Parameters of :class:`FrontierPlanner` (metres, seconds, cells)."""

    min_cluster: int = 5  # frontier clusters smaller than this are noise
    gain_per_cell: float = 0.1  # seconds of path worth one frontier cell of the target's cluster
    gain_cap: int = 40
    gain_jitter: float = 0.15  # log-normal spread of the gains (only with a random generator)
    turn_cost: float = 1.0  # seconds per radian of bearing to the target ...
    narrow_turn_factor: float = 8.0  # ... times this where the drone has no room to turn
    keep_bonus: float = 2.0  # seconds in favour of cells near the previous target (hysteresis)
    keep_radius: float = 0.5
    view_distance: float = 1.5  # a frontier cell is seen from at most this far ...
    view_angles: tuple[float, ...] = (0.0, 0.35, -0.35, 0.7, -0.7)  # ... along these rays (rad)
    view_cost: float = 1.0  # seconds per metre between the viewpoint and the frontier cell
    view_clearance: float = 0.55  # the drone turns in place at the viewpoint: it needs room
    first_round: int = 16  # wavefront passes before the first look at the frontiers
    escape_radius: float = 0.8  # when the drone's cell is not traversable, cells this close ...
    escape_clearance: float = 0.29  # ... with at least this clearance are usable ...
    escape_cost: float = 4.0  # ... at this many times the base cost


@dataclass
class Plan:
    """A target frontier cell, the traversable cell it is seen from, and the path there."""

    target: tuple[int, int]
    target_xy: tuple[float, float]
    goal: tuple[int, int]
    tracker: PathTracker
    watched: np.ndarray  # per path point: clear by the inflation when planned (checked for blocks)
    roomy_goal: bool  # the goal had view_clearance when planned (checked too)
    relaxed: bool = False  # planned with the fallback inflation
    facing: bool = False  # arrived: turning towards the target
    faced_steps: int = 0


class FrontierPlanner:
    """Chooses frontier targets on a grid of geometry ``spec`` (module docstring).

    :attr:`clearance` holds the clearance map of the last call.
    """

    def __init__(self, spec: GridSpec, config: TargetConfig) -> None:
        self.spec = spec
        self.config = config
        self.clearance: np.ndarray | None = None

    def plan(
        self,
        states: np.ndarray,
        pose: tuple[float, float, float],
        profile: CostProfile,
        excluded: np.ndarray,
        known_free: np.ndarray,
        previous: Plan | None = None,
        rng: np.random.Generator | None = None,
        nearest: bool = False,
    ) -> Plan | None:
        """The best target from ``pose`` ``(x, y, yaw)``, or None when no frontier cell outside
        ``excluded`` can be seen from a reachable cell. ``known_free`` cells count as FREE
        (where the drone has been); ``rng`` jitters the gains; ``nearest`` ignores the gains
        (the cheapest frontier to reach wins)."""
        cfg, spec = self.config, self.spec
        res = spec.resolution
        grid = planning_states(states)
        grid[known_free & (grid == _UNKNOWN)] = _FREE
        free = grid == _FREE
        clearance = clearance_map(~free, res)
        self.clearance = clearance
        costs = step_costs(clearance, profile, res)
        x, y, yaw = pose
        iy, ix = spec.world_to_cell(x, y)
        start = (int(iy), int(ix))
        self._open_escape(costs, free, clearance, start, res / profile.speed)

        cells, clusters, sizes = self._candidates(grid, excluded)
        if cells.shape[0] == 0:
            return None
        gain = np.minimum(sizes, cfg.gain_cap).astype(np.float64)
        if rng is not None and cfg.gain_jitter > 0:
            noise = np.clip(rng.standard_normal(int(clusters.max()) + 1), -3.0, 3.0)
            gain *= np.exp(cfg.gain_jitter * noise)[clusters]
        wx, wy = spec.cell_to_world(cells[:, 0], cells[:, 1])
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(wy - y, wx - x) - yaw))))
        # Where the drone cannot turn in place (a doorway), targets behind it are far worse.
        narrow = clearance[start] < profile.turn_clearance
        turn_cost = cfg.turn_cost * (cfg.narrow_turn_factor if narrow else 1.0)
        base = (0.0 if nearest else cfg.gain_per_cell) * gain - turn_cost * bearing
        if previous is not None:
            d2 = ((cells - np.asarray(previous.target)) ** 2).sum(axis=1)
            base += cfg.keep_bonus * (d2 <= (cfg.keep_radius / res) ** 2)
        best_possible = float(base.max())
        directions = unknown_directions(grid, cells)
        roomy = clearance >= cfg.view_clearance

        wave = Wavefront(costs, start)
        rounds = cfg.first_round
        while True:
            wave.run(until=rounds)
            field = wave.field
            cost, view = viewpoints(
                field,
                free,
                roomy,
                cells,
                directions,
                math.ceil(cfg.view_distance / res),
                cfg.view_angles,
                cfg.view_cost * res,
            )
            utility = base - cost
            best = int(np.argmax(utility))
            if wave.converged or utility[best] >= best_possible - wave.exact_radius:
                break
            rounds *= 2
        if not math.isfinite(utility[best]):
            return None
        goal = (int(view[best, 0]), int(view[best, 1]))
        path = descend(field, costs, goal, np.isfinite(costs))[::-1]
        points = cells_to_world(path, spec.origin, res)
        points[0] = (x, y)
        rows, cols = np.asarray(path).reshape(-1, 2).T
        return Plan(
            target=(int(cells[best, 0]), int(cells[best, 1])),
            target_xy=(float(wx[best]), float(wy[best])),
            goal=goal,
            tracker=PathTracker(points),
            watched=clearance[rows, cols] >= profile.min_clearance,
            roomy_goal=bool(clearance[goal] >= cfg.view_clearance),
        )

    def _candidates(
        self, grid: np.ndarray, excluded: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frontier cells ``(n, 2)`` of big enough clusters, their cluster labels and sizes."""
        frontier = frontier_mask(grid) & ~excluded
        _, labels, stats, _ = cv2.connectedComponentsWithStats(
            frontier.view(np.uint8), connectivity=8
        )
        fy, fx = np.nonzero(frontier)
        lab = labels[fy, fx]
        size = stats[lab, cv2.CC_STAT_AREA]
        keep = size >= self.config.min_cluster
        return np.stack((fy[keep], fx[keep]), axis=1), lab[keep], size[keep]

    def _open_escape(
        self,
        costs: np.ndarray,
        free: np.ndarray,
        clearance: np.ndarray,
        start: tuple[int, int],
        cell_time: float,
    ) -> None:
        """When the drone's own cell is not traversable (it drifted close to a wall), FREE cells
        near it with at least ``escape_clearance`` become usable at ``escape_cost`` times the
        base cost, so it can leave."""
        if math.isfinite(costs[start]):
            return
        cfg = self.config
        r = math.ceil(cfg.escape_radius / self.spec.resolution)
        iy, ix = start
        rows = slice(max(iy - r, 0), iy + r + 1)
        cols = slice(max(ix - r, 0), ix + r + 1)
        sub = costs[rows, cols]
        usable = free[rows, cols] & (clearance[rows, cols] >= cfg.escape_clearance)
        sub[usable & ~np.isfinite(sub)] = cell_time * cfg.escape_cost


def target_visible(states: np.ndarray, target: tuple[int, int], radius_cells: float) -> bool:
    """Whether a frontier cell of ``states`` still lies within ``radius_cells`` of ``target``
    (the target is gone once the drone has seen its surroundings)."""
    r = math.ceil(radius_cells) + 1
    iy, ix = target
    y0, x0 = max(iy - r, 0), max(ix - r, 0)
    ry, rx = np.nonzero(frontier_mask(states[y0 : iy + r + 1, x0 : ix + r + 1]))
    if ry.size == 0:
        return False
    d2 = (ry + y0 - iy) ** 2 + (rx + x0 - ix) ** 2
    return bool(d2.min() <= radius_cells * radius_cells)


def mark_disk(mask: np.ndarray, cell: tuple[int, int], radius_cells: float) -> None:
    """Set the cells of ``mask`` within ``radius_cells`` of ``cell`` (in place)."""
    iy, ix = cell
    cv2.circle(mask.view(np.uint8), (ix, iy), round(radius_cells), 1, -1)
