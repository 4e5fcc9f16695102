"""Pilots that fly the drone: the scripted frontier expert, a reactive wanderer, teleoperation.

See docs/frontier_expert.md for the frontier expert.
"""

from uav_lerobot.experts.base import EpisodeControl, Pilot, ScriptedPilot
from uav_lerobot.experts.frontier import FrontierConfig, FrontierExpert, frontier_config
from uav_lerobot.experts.reactive import ReactiveWanderer

__all__ = [
    "EpisodeControl",
    "FrontierConfig",
    "FrontierExpert",
    "Pilot",
    "ReactiveWanderer",
    "ScriptedPilot",
    "frontier_config",
]
