"""Fixtures of the ``uav_bc`` tests: env observations stored in a real LeRobot dataset and
policies built from the dataset schema. The slow shared ones (``recorded_tiny_dataset``,
``uav_bc_training_run``, ``trained_uav_bc_checkpoint``: a real ``uav-record`` +
``lerobot-train`` run) live in ``tests/conftest.py``, session-scoped, so the training runs once
for ``tests/policies/`` and ``tests/envs/`` together."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from lerobot.configs import FeatureType

import uav_lerobot.envs  # noqa: F401  (registers the gym id)
from uav_lerobot.data.features import dataset_features, frame_from_step


@dataclass(frozen=True)
class EnvFrames:
    """Env observations and the dataset that stores them, frame for frame."""

    observations: list[dict[str, np.ndarray]]
    dataset: Any  # the LeRobotDataset, reopened from disk


def _env_observations(steps: int) -> list[dict[str, np.ndarray]]:
    env = gym.make("uav_lerobot/Explore-v0", scene="tiny", observations="all")
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    observations = [obs]
    for _ in range(steps - 1):
        obs, *_ = env.step(np.array([rng.uniform(0.3, 1.0), rng.uniform(-1, 1)], np.float32))
        observations.append(obs)
    env.close()
    return observations


@pytest.fixture(scope="module")
def env_frames(tmp_path_factory: pytest.TempPathFactory) -> EnvFrames:
    """Six consecutive env observations of the tiny scene (moving, so velocities are non-zero)
    and a finalized LeRobot dataset holding them as ``uav-record`` writes them."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    observations = _env_observations(6)
    root = tmp_path_factory.mktemp("env_frames") / "ds"
    ds = LeRobotDataset.create(
        "local/env_frames", fps=4, features=dataset_features(), root=root, use_videos=False
    )
    info = {"pose": np.zeros(4, np.float32), "coverage": 0.0}
    for obs in observations:
        ds.add_frame(frame_from_step(obs, np.array([0.5, 0.0]), 0.0, False, False, info))
    ds.save_episode()
    ds.finalize()
    return EnvFrames(observations, LeRobotDataset("local/env_frames", root=root))


@pytest.fixture
def make_config() -> Callable[..., object]:
    """``make_config(observations="O4", drop=(), **fields)``: a ``UAVBCConfig`` whose features
    are those ``lerobot-train`` derives from a uav-lerobot dataset, minus the keys ``drop``."""
    from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
    from lerobot_policy_uav.observations import dataset_input_features

    def make(observations: str = "O4", drop: tuple[str, ...] = (), **fields: object) -> object:
        features = {k: v for k, v in dataset_input_features().items() if k not in drop}
        return UAVBCConfig(
            observations=observations,
            device="cpu",
            input_features={k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
            output_features={k: v for k, v in features.items() if v.type is FeatureType.ACTION},
            **fields,
        )

    return make
