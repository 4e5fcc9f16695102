"""Pilots that fly the drone: the scripted frontier expert, its smooth-turn variant, a reactive
wanderer, teleoperation.

See docs/frontier_expert.md for the frontier expert, docs/smooth_expert.md for the smooth one.
"""

from uav_lerobot.experts.base import EpisodeControl, Pilot, ScriptedPilot
from uav_lerobot.experts.frontier import FrontierConfig, FrontierExpert, frontier_config
from uav_lerobot.experts.reactive import ReactiveWanderer
from uav_lerobot.experts.smooth import SmoothConfig, SmoothExpert

__all__ = [
    "EpisodeControl",
    "FrontierConfig",
    "FrontierExpert",
    "Pilot",
    "ReactiveWanderer",
    "ScriptedPilot",
    "SmoothConfig",
    "SmoothExpert",
    "frontier_config",
]
