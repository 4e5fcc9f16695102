"""Rerun views of episodes: dataset playback and live rollouts (``uav-viz``, docs/viz.md).

Build an :class:`Episode` (:func:`rollout_episode` or :func:`dataset_episode`), then log it with
:func:`log_episode` into a recording whose default layout is :func:`episode_blueprint`.
"""

from uav_lerobot.viz.blueprint import episode_blueprint
from uav_lerobot.viz.episode import Episode, Event
from uav_lerobot.viz.logger import log_episode
from uav_lerobot.viz.playback import dataset_episode
from uav_lerobot.viz.rollout import make_pilot, rollout_episode

__all__ = [
    "Episode",
    "Event",
    "dataset_episode",
    "episode_blueprint",
    "log_episode",
    "make_pilot",
    "rollout_episode",
]
