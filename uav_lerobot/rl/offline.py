"""Expert demonstrations for demo mixing: a LeRobot dataset read into a :class:`ReplayBuffer`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from tqdm import tqdm

from uav_lerobot.data.features import decode_frame
from uav_lerobot.rl.buffer import ReplayBuffer


def load_demonstrations(
    repo_id: str,
    root: str | Path | None,
    observation_space: spaces.Dict,
    progress: bool = True,
) -> ReplayBuffer:
    """Every episode of the dataset as transitions (frame ``t``: ``o_t``, ``a_t``, ``r_t``;
    the next observation is frame ``t + 1``). An episode that ends in a terminal state keeps
    its last transition; a truncated one drops it (there is no stored successor to bootstrap
    from). Only the observation keys of ``observation_space`` are kept, and only those need to
    be in the dataset (a copy without the images works for O4). ``ValueError`` if one is not."""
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
        buffer.add_episode(
            observations,
            np.stack([f["action"] for f in decoded]),
            np.concatenate([f["reward"] for f in decoded]),
            terminated,
        )
    if buffer.size == 0:
        raise ValueError(f"dataset {repo_id} holds no usable transition")
    return buffer
