"""The gymnasium exploration env (``uav_lerobot/Explore-v0``), its observation sets and rewards."""

from uav_lerobot.envs.observations import ALL_KEYS, OBSERVATION_SETS, resolve_observation_keys
from uav_lerobot.envs.registration import ENV_ID, MAX_EPISODE_STEPS
from uav_lerobot.envs.rewards import RewardWeights

__all__ = [
    "ALL_KEYS",
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "OBSERVATION_SETS",
    "RewardWeights",
    "resolve_observation_keys",
]
