"""Occupancy grid, explorable area and coverage, egocentric crop, frontiers and the frontier
guide (docs/mapping.md)."""

from uav_lerobot.mapping.cells import (
    MAP_CLASS_COLORS,
    MAP_CLASS_NAMES,
    NUM_MAP_CLASSES,
    CellState,
    MapClass,
)
from uav_lerobot.mapping.egocentric import EgocentricMapper, one_hot_map
from uav_lerobot.mapping.explorable import explorable_mask, floor_mask, obstacle_mask
from uav_lerobot.mapping.frontier_guide import FrontierGuide
from uav_lerobot.mapping.frontiers import (
    FrontierCluster,
    frontier_clusters,
    frontier_mask,
    planning_states,
)
from uav_lerobot.mapping.grid import GridSpec, OccupancyGrid

__all__ = [
    "MAP_CLASS_COLORS",
    "MAP_CLASS_NAMES",
    "NUM_MAP_CLASSES",
    "CellState",
    "EgocentricMapper",
    "FrontierCluster",
    "FrontierGuide",
    "GridSpec",
    "MapClass",
    "OccupancyGrid",
    "explorable_mask",
    "floor_mask",
    "frontier_clusters",
    "frontier_mask",
    "obstacle_mask",
    "one_hot_map",
    "planning_states",
]
