"""Expert demonstrations for demo mixing: a LeRobot dataset read into a :class:`ReplayBuffer`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from tqdm import tqdm

from uav_lerobot.data.features import decode_frame
from uav_lerobot.envs.observations import FRONTIER_GUIDE
from uav_lerobot.mapping.frontier_guide import DISTANCE_SCALE
from uav_lerobot.rl.buffer import ReplayBuffer


def shaped_rewards(
    rewards: np.ndarray, guides: np.ndarray, terminated: bool, weight: float, gamma: float
) -> np.ndarray:
    """An episode's rewards with the frontier shaping term of
    :class:`~uav_lerobot.envs.frontier_shaping.FrontierShapingWrapper` added: ``r_t + gamma *
    phi(s_{t+1}) - phi(s_t)``, ``phi = -weight * L``, ``L`` read off frame ``t``'s frontier guide
    (``guides``, ``(T, 3)``), and ``phi = 0`` after the last frame of a terminated episode (the
    last reward of a truncated one has no successor; the buffer drops it)."""
    distance = guides[:, 2].astype(np.float64) * DISTANCE_SCALE
    potential = -weight * distance
    following = np.append(potential[1:], 0.0 if terminated else potential[-1])
    return (rewards + gamma * following - potential).astype(np.float32)


def load_demonstrations(
    repo_id: str,
    root: str | Path | None,
    observation_space: spaces.Dict,
    progress: bool = True,
    frontier_shaping: tuple[float, float] | None = None,
) -> ReplayBuffer:
    """Every episode of the dataset as transitions (frame ``t``: ``o_t``, ``a_t``, ``r_t``;
    the next observation is frame ``t + 1``). An episode that ends in a terminal state keeps
    its last transition; a truncated one drops it (there is no stored successor to bootstrap
    from). Only the observation keys of ``observation_space`` are kept, and only those need to
    be in the dataset (a copy without the images works for O4). ``ValueError`` if one is not.
    ``frontier_shaping=(weight, gamma)`` adds the training envs' shaping term to the rewards
    (:func:`shaped_rewards`; the dataset needs ``observation.frontier_guide``)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.features import OBSERVATION_FEATURES

    dataset = LeRobotDataset(repo_id, root=root)
    keys = list(observation_space.spaces)
    missing = [
        OBSERVATION_FEATURES[k] for k in keys if OBSERVATION_FEATURES[k] not in dataset.features
    ]
    if missing:
        raise ValueError(
            f"dataset {repo_id} lacks {', '.join(missing)}, which these observations need"
        )
    if frontier_shaping and OBSERVATION_FEATURES[FRONTIER_GUIDE] not in dataset.features:
        raise ValueError(
            f"dataset {repo_id} lacks {OBSERVATION_FEATURES[FRONTIER_GUIDE]}, which "
            "--env.frontier_shaping needs to shape its rewards"
        )
    total = dataset.num_frames
    buffer = ReplayBuffer(max(total, 8), observation_space, num_envs=1)
    episodes = dataset.meta.episodes
    frames = iter(tqdm(range(total), desc=f"demos {repo_id}", unit="frame", disable=not progress))
    for episode in range(dataset.num_episodes):
        start = int(episodes[episode]["dataset_from_index"])
        stop = int(episodes[episode]["dataset_to_index"])
        decoded = []
        for index in range(start, stop):
            next(frames, None)
            decoded.append(decode_frame(dataset[index], depth_unit="mm"))
        observations = {
            key: np.stack([f[key] for f in decoded]).astype(observation_space[key].dtype)
            for key in keys
        }
        last = decoded[-1]
        terminated = bool(last["done"][0]) and not bool(last["truncated"][0])
        rewards = np.concatenate([f["reward"] for f in decoded])
        if frontier_shaping:
            guides = np.stack([f[FRONTIER_GUIDE] for f in decoded])
            rewards = shaped_rewards(rewards, guides, terminated, *frontier_shaping)
        buffer.add_episode(
            observations, np.stack([f["action"] for f in decoded]), rewards, terminated
        )
    if buffer.size == 0:
        raise ValueError(f"dataset {repo_id} holds no usable transition")
    return buffer
