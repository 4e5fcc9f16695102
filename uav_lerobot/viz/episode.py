"""One episode as whole-episode arrays, ready for columnar logging to Rerun.

Step ``k`` is the state after ``k`` policy steps: observation, pose and coverage of that state,
and (for ``k < len(actions)``) the action taken from it with the reward it earned, LeRobot's
frame convention. A live rollout therefore has one more state than actions (its final state); a
recorded dataset episode has as many (the dataset keeps no final observation). An event is
logged at the first step whose state shows it: a collision or success caused by the action of
step ``k`` appears at step ``k + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.schema import FloorPlan

#: Default stride (steps) between logged world-grid snapshots.
GRID_EVERY = 4


@dataclass(frozen=True)
class Event:
    """Something that happened at ``step``: a TextLog line with a level (``INFO``, ``WARN``...)."""

    step: int
    level: str
    text: str


@dataclass
class Episode:
    """Whole-episode arrays of one flight (see the module docstring for the step convention).

    ``grids`` are world-grid snapshots (:class:`~uav_lerobot.mapping.cells.CellState` codes,
    indexed ``[iy, ix]`` like :attr:`OccupancyGrid.states`) taken at the steps ``grid_steps``.
    """

    title: str
    plan: FloorPlan
    grid_spec: GridSpec
    dt: float  # seconds of sim time per step
    pose: np.ndarray  # (N, 4) float: x, y, z, yaw
    depth: np.ndarray  # (N, H, W) float32 metres
    semantic: np.ndarray  # (N, H, W) uint8 SemanticClass ids
    occupancy: np.ndarray  # (N, 64, 64) uint8 MapClass ids (egocentric map)
    coverage: np.ndarray  # (N,) float in [0, 1]
    actions: np.ndarray  # (A, 2) float, A == N or N - 1: forward, yaw rate
    rewards: np.ndarray  # (A,) float
    grid_steps: np.ndarray  # (M,) int, increasing
    grids: np.ndarray  # (M, ny, nx) uint8
    events: list[Event] = field(default_factory=list)
    # Coverage after the last action when no state holds it (a dataset episode: its provenance's
    # final_coverage); None: the last state's.
    final_coverage: float | None = None

    @property
    def end_coverage(self) -> float:
        """The coverage the episode ended with (after its last action)."""
        return float(self.coverage[-1] if self.final_coverage is None else self.final_coverage)

    def __post_init__(self) -> None:
        n = len(self.pose)
        if n == 0:
            raise ValueError("an episode needs at least one state")
        for name in ("depth", "semantic", "occupancy", "coverage"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} has {len(getattr(self, name))} rows, pose has {n}")
        if len(self.actions) not in (n, n - 1) or len(self.rewards) != len(self.actions):
            raise ValueError(
                f"{len(self.actions)} actions and {len(self.rewards)} rewards for {n} states"
            )
        if len(self.grids) != len(self.grid_steps) or self.grids.shape[1:] != self.grid_spec.shape:
            raise ValueError("grid snapshots do not match grid_steps or the grid spec")

    @property
    def num_states(self) -> int:
        """Number of states (rows on the ``step`` timeline of per-state entities)."""
        return len(self.pose)


def snapshot_due(step: int, every: int) -> bool:
    """Whether the world grid of ``step`` is snapshotted at stride ``every`` (the last state is
    always snapshotted too, by the builders)."""
    if every < 1:
        raise ValueError(f"grid stride must be >= 1, got {every}")
    return step % every == 0


def room_indices(plan: FloorPlan, xy: np.ndarray) -> np.ndarray:
    """Index into ``plan.rooms`` of the space containing each point ``xy`` (N, 2); -1 outside
    every space (in a wall or doorway), the first space where rectangles touch."""
    rects = np.array([s.rect.as_list() for s in plan.rooms], dtype=np.float64)
    x, y = np.asarray(xy, dtype=np.float64).reshape(-1, 2).T[:, :, None]
    inside = (rects[:, 0] <= x) & (x <= rects[:, 2]) & (rects[:, 1] <= y) & (y <= rects[:, 3])
    return np.where(inside.any(axis=1), inside.argmax(axis=1), -1)


def room_events(plan: FloorPlan, pose: np.ndarray) -> list[Event]:
    """The spawn space at step 0, then an ``INFO`` event at the first step inside each new space."""
    rooms = room_indices(plan, np.asarray(pose)[:, :2])
    events: list[Event] = []
    seen: set[int] = set()
    for step, room in enumerate(rooms.tolist()):
        if room < 0 or room in seen:
            continue
        seen.add(room)
        verb = "started in" if step == 0 else "entered"
        events.append(Event(step, "INFO", f"{verb} {plan.rooms[room].kind} {plan.rooms[room].id}"))
    return events
