"""Gymnasium registration of ``uav_lerobot/Explore-v0``."""

import math

import gymnasium as gym

from uav_lerobot.sim.spec import DEFAULT_CLOCK

ENV_ID = "uav_lerobot/Explore-v0"
#: The episode time limit (s of sim time, the thesis's), the default of the env and of every CLI.
TIME_LIMIT_S = 1500.0
#: :data:`TIME_LIMIT_S` in policy steps (6000 at 4 Hz): the registration's ``TimeLimit``.
MAX_EPISODE_STEPS = math.ceil(TIME_LIMIT_S / DEFAULT_CLOCK.policy_dt - 1e-9)


def register_envs() -> None:
    """Register the exploration env with gymnasium (idempotent)."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="uav_lerobot.envs.explore_env:ExploreEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
