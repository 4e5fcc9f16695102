"""Gymnasium registration of ``uav_lerobot/Explore-v0``."""

import gymnasium as gym

ENV_ID = "uav_lerobot/Explore-v0"
#: 1500 s of sim time at 4 Hz policy rate.
MAX_EPISODE_STEPS = 6000


def register_envs() -> None:
    """Register the exploration env with gymnasium (idempotent)."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="uav_lerobot.envs.explore_env:ExploreEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
