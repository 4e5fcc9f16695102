"""Path planning on the drone's own occupancy grid (never the floor plan).

Everything here works on a ``(ny, nx)`` array of :class:`~uav_lerobot.mapping.cells.CellState`
codes at resolution ``res``:

* :func:`~uav_lerobot.mapping.frontiers.planning_states` fills unknown pin-holes left between
  diverging rays;
* :func:`clearance_map` is the distance from each cell centre to the nearest blocked cell centre
  (:func:`~uav_lerobot.mapping.distance.distance_to_closed`, exact Euclidean); the expert
  blocks every cell that is not FREE, so unseen wall corners count as walls;
* :func:`step_costs` turns it into the cost (seconds) of entering each cell: infinite where the
  drone may not be (closer to a blocked cell than the inflation radius), shaped by a
  :class:`CostProfile` (keep to the middle of passages, or hug the walls);
* :class:`Wavefront` / :func:`wavefront` is a weighted 8-connected wavefront (Jacobi
  Bellman-Ford relaxation) from the drone's cell, vectorised with ``cv2.erode``: one full-grid
  pass per cell of the longest shortest path at most, never a Python loop over cells, and it
  can stop early with exact values inside a known radius;
* :func:`viewpoints` finds, for each frontier cell, the cheapest reachable cell it is seen from
  (in line of sight, from its free side); :func:`descend` walks a field down to its source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.distance import distance_to_closed

_UNKNOWN, _FREE, _OCCUPIED = int(CellState.UNKNOWN), int(CellState.FREE), int(CellState.OCCUPIED)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
_DIAG = np.array([[1, 0, 1], [0, 1, 0], [1, 0, 1]], dtype=np.uint8)
_SQRT2 = math.sqrt(2.0)
#: 8-neighbour offsets (dy, dx) and their lengths in cells.
NEIGHBOURS: tuple[tuple[int, int, float], ...] = tuple(
    (dy, dx, _SQRT2 if dy and dx else 1.0) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx
)

Cell = tuple[int, int]


@dataclass(frozen=True)
class CostProfile:
    """How the planner prices a cell (all distances in metres, times in seconds).

    A cell is traversable when its clearance (to the nearest cell that is not FREE: walls, and
    unexplored space, which may hide walls) is at least ``min_clearance``.
    Entering it costs ``res / speed`` times a factor: ``1 + near_weight * u**2`` with
    ``u = (comfort_clearance - clearance) / (comfort_clearance - min_clearance)`` clipped to
    [0, 1] (stay away from obstacles), plus ``turn_weight`` where the clearance is below
    ``turn_clearance`` (the drone could not turn in place there: only cross such cells, in
    doorways, never travel along them), plus ``far_weight * clip((clearance - hug_clearance) /
    hug_span, 0, 1)`` (stay near obstacles: the challenging mode's wall hugging).
    """

    min_clearance: float = 0.35
    comfort_clearance: float = 0.8
    near_weight: float = 8.0
    turn_clearance: float = 0.47
    turn_weight: float = 20.0
    hug_clearance: float = math.inf
    hug_span: float = 1.0
    far_weight: float = 0.0
    speed: float = 0.8

    def __post_init__(self) -> None:
        if not 0 < self.min_clearance < self.comfort_clearance:
            raise ValueError("need 0 < min_clearance < comfort_clearance")
        if self.speed <= 0 or self.hug_span <= 0:
            raise ValueError("speed and hug_span must be > 0")


def clearance_map(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """``(ny, nx)`` float32: metres from each cell centre to the nearest ``blocked`` cell centre
    (``inf`` everywhere when nothing is blocked)."""
    open_ = ~blocked
    if open_.all():
        return np.full(blocked.shape, np.inf, dtype=np.float32)
    dist = distance_to_closed(open_)
    dist *= resolution
    return dist


def step_costs(clearance: np.ndarray, profile: CostProfile, resolution: float) -> np.ndarray:
    """Cost (s) of entering each cell under ``profile`` given its ``clearance`` (m, zero on
    blocked cells); ``inf`` where it is not traversable."""
    span = profile.comfort_clearance - profile.min_clearance
    u = np.clip((profile.comfort_clearance - clearance) / span, 0.0, 1.0)
    factor = 1.0 + profile.near_weight * u * u
    factor += profile.turn_weight * (clearance < profile.turn_clearance)
    if profile.far_weight > 0.0:
        far = np.clip((clearance - profile.hug_clearance) / profile.hug_span, 0.0, 1.0)
        factor += profile.far_weight * far
    cost = (factor * (resolution / profile.speed)).astype(np.float32)
    cost[clearance < profile.min_clearance] = np.inf
    return cost


def _bounding_window(mask: np.ndarray, cell: Cell) -> tuple[slice, slice]:
    """Rows and columns spanning ``mask`` and ``cell``, one cell of margin."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    r0 = min(int(rows[0]) if rows.size else cell[0], cell[0]) - 1
    r1 = max(int(rows[-1]) if rows.size else cell[0], cell[0]) + 2
    c0 = min(int(cols[0]) if cols.size else cell[1], cell[1]) - 1
    c1 = max(int(cols[-1]) if cols.size else cell[1], cell[1]) + 2
    ny, nx = mask.shape
    return slice(max(r0, 0), min(r1, ny)), slice(max(c0, 0), min(c1, nx))


def _relax(field: np.ndarray, cost: np.ndarray, cost_diag: np.ndarray) -> np.ndarray:
    """One Jacobi pass: each cell takes its cheapest 8-neighbour plus the cost of entering it."""
    straight = cv2.erode(field, _CROSS)
    straight += cost
    diagonal = cv2.erode(field, _DIAG)
    diagonal += cost_diag
    np.minimum(straight, diagonal, out=straight)
    np.minimum(straight, field, out=straight)
    return straight


class Wavefront:
    """Least cost from ``start`` to every cell, computed in rounds (see :func:`wavefront`).

    After ``k`` passes, every cell whose least cost is at most ``k * min_step`` holds its exact
    value (a cheaper path would have fewer than ``k`` moves), and every finite value is the cost
    of a real path. The caller may stop early once nothing beyond that radius could matter.
    """

    def __init__(self, costs: np.ndarray, start: Cell) -> None:
        finite = np.isfinite(costs)
        self.shape = costs.shape
        self._rows, self._cols = _bounding_window(finite, start)
        self._cost = np.ascontiguousarray(costs[self._rows, self._cols])
        self._cost_diag = self._cost * np.float32(_SQRT2)
        self._field = np.full(self._cost.shape, np.inf, dtype=np.float32)
        self._field[start[0] - self._rows.start, start[1] - self._cols.start] = 0.0
        self.min_step = float(costs[finite].min()) if finite.any() else math.inf
        self.iterations = 0
        self.converged = False

    def run(self, until: int | None = None, check_every: int = 4) -> None:
        """Relax until convergence or until ``until`` passes in total."""
        limit = self._cost.size if until is None else until
        while not self.converged and self.iterations < limit:
            relaxed = _relax(self._field, self._cost, self._cost_diag)
            self.iterations += 1
            if self.iterations % check_every == 0 and np.array_equal(relaxed, self._field):
                self.converged = True
            self._field = relaxed

    @property
    def exact_radius(self) -> float:
        """Costs up to this value are final (``inf`` once converged)."""
        return math.inf if self.converged else self.iterations * self.min_step

    @property
    def field(self) -> np.ndarray:
        """The current costs on the full grid (float32, ``inf`` where not reached)."""
        out = np.full(self.shape, np.inf, dtype=np.float32)
        out[self._rows, self._cols] = self._field
        return out


def wavefront(costs: np.ndarray, start: Cell) -> np.ndarray:
    """Least cost from ``start`` to every cell (float32, ``inf`` where unreachable).

    Moving into cell ``v`` costs ``costs[v]`` straight and ``sqrt(2) * costs[v]`` diagonally; the
    start itself may be untraversable (the drone may have drifted close to a wall). Runs
    Jacobi passes (:func:`cv2.erode` takes the cheapest neighbour) on the bounding box of the
    finite costs until no value changes.
    """
    wave = Wavefront(costs, start)
    wave.run()
    return wave.field


def unknown_directions(states: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``(n, 2)`` unit vectors ``(dy, dx)`` from each cell towards its UNKNOWN 4-neighbours
    (their mean direction; zero where they cancel out). Cells on the grid border see no
    neighbour beyond it."""
    unknown = np.pad(states == _UNKNOWN, 1, constant_values=False)
    iy, ix = cells[:, 0] + 1, cells[:, 1] + 1
    dy = unknown[iy + 1, ix].astype(np.float64) - unknown[iy - 1, ix]
    dx = unknown[iy, ix + 1].astype(np.float64) - unknown[iy, ix - 1]
    norm = np.hypot(dy, dx)
    out = np.zeros((cells.shape[0], 2))
    ok = norm > 0
    out[ok, 0] = dy[ok] / norm[ok]
    out[ok, 1] = dx[ok] / norm[ok]
    return out


def viewpoints(
    field: np.ndarray,
    free: np.ndarray,
    stand: np.ndarray,
    cells: np.ndarray,
    directions: np.ndarray,
    max_cells: int,
    angles: tuple[float, ...],
    cost_per_cell: float,
) -> tuple[np.ndarray, np.ndarray]:
    """For each frontier cell, the cheapest place it can be seen from, and that price.

    From cell ``cells[i]`` a fan of rays leaves *away* from its unknown side
    (``-directions[i]`` turned by each of ``angles``), sampled every cell up to ``max_cells``
    cells and cut at the first cell that is not ``free``; a sample in ``stand`` is a candidate
    viewpoint with price ``field[sample] + cost_per_cell * distance``, so the segment from the
    viewpoint through the frontier cell runs over free cells only (line of sight into the
    unknown). Returns the ``(n,)`` float prices (``inf`` where no sample is reachable) and the
    ``(n, 2)`` viewpoint cells ``(iy, ix)``.
    """
    n = cells.shape[0]
    ny, nx = field.shape
    steps = np.arange(max_cells + 1, dtype=np.float64)
    rot = np.asarray(angles, dtype=np.float64)
    back = -directions
    cos, sin = np.cos(rot)[None, :], np.sin(rot)[None, :]
    ray_y = back[:, 0:1] * cos + back[:, 1:2] * sin  # (n, a): rotate (dy, dx) by each angle
    ray_x = back[:, 1:2] * cos - back[:, 0:1] * sin
    sy = cells[:, 0, None, None] + 0.5 + ray_y[:, :, None] * steps  # (n, a, s), cell units
    sx = cells[:, 1, None, None] + 0.5 + ray_x[:, :, None] * steps
    iy = np.floor(sy).astype(np.intp)
    ix = np.floor(sx).astype(np.intp)
    inside = (iy >= 0) & (iy < ny) & (ix >= 0) & (ix < nx)
    np.clip(iy, 0, ny - 1, out=iy)
    np.clip(ix, 0, nx - 1, out=ix)
    clear = np.logical_and.accumulate(inside & free[iy, ix], axis=2)
    usable = clear & stand[iy, ix]
    price = np.where(usable, field[iy, ix] + cost_per_cell * steps, np.inf).reshape(n, -1)
    best = np.argmin(price, axis=1)
    rows = np.arange(n)
    view = np.stack((iy.reshape(n, -1)[rows, best], ix.reshape(n, -1)[rows, best]), axis=1)
    return price[rows, best], view


def descend(field: np.ndarray, costs: np.ndarray, cell: Cell, allowed: np.ndarray) -> list[Cell]:
    """Cells from ``cell`` down ``field`` to its zero (the wavefront's start), ``cell`` first.

    Each move goes to the ``allowed`` neighbour ``n`` minimising ``field[n] + len * costs[cell]``
    (the predecessor on a least-cost path), and stops at a cell without a lower neighbour. Once
    the walk enters an ``allowed`` cell it stays in allowed cells.
    """
    ny, nx = field.shape
    path = [cell]
    iy, ix = cell
    current = float(field[iy, ix])
    if not math.isfinite(current):
        return path
    inside = bool(allowed[iy, ix])
    for _ in range(field.size):
        if current <= 0.0:
            break
        c = float(costs[iy, ix]) if math.isfinite(costs[iy, ix]) else 0.0
        best_score, best_value, best_cell = math.inf, current, None
        for dy, dx, length in NEIGHBOURS:
            jy, jx = iy + dy, ix + dx
            if not (0 <= jy < ny and 0 <= jx < nx) or (inside and not allowed[jy, jx]):
                continue
            value = float(field[jy, jx])
            score = value + length * c
            if value < current and score < best_score:
                best_score, best_value, best_cell = score, value, (jy, jx)
        if best_cell is None:
            break
        iy, ix = best_cell
        current = best_value
        inside = inside or bool(allowed[iy, ix])
        path.append(best_cell)
    return path


def cells_to_world(
    cells: np.ndarray | list[Cell], origin: tuple[float, float], resolution: float
) -> np.ndarray:
    """``(n, 2)`` world ``(x, y)`` of cell centres given as ``(iy, ix)`` rows."""
    arr = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    x = origin[0] + (arr[:, 1] + 0.5) * resolution
    y = origin[1] + (arr[:, 0] + 0.5) * resolution
    return np.stack((x, y), axis=1)
