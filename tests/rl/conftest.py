"""Shared fixtures of the RL tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.observations import dataset_input_features
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

VELOCITY_STATS = {
    "observation.linear_velocity": {
        "mean": np.array([0.3, 0.0, 0.0]),
        "std": np.array([0.2, 0.1, 0.0]),
    },
    "observation.angular_velocity": {"mean": np.zeros(3), "std": np.array([0.0, 0.0, 0.5])},
}


@pytest.fixture
def make_bc_checkpoint() -> Callable[..., Path]:
    """A function writing an untrained (seeded, mean-biased) ``uav_bc`` checkpoint:
    ``make_bc_checkpoint(observations, path, head="gaussian", **network fields)``."""
    return _bc_checkpoint


def _bc_checkpoint(
    observations: str, path: Path, head: str = "gaussian", **network: object
) -> Path:
    features = dataset_input_features()
    config = UAVBCConfig(
        observations=observations,
        device="cpu",
        input_features={k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
        output_features={k: v for k, v in features.items() if v.type is FeatureType.ACTION},
        head=head,
        **network,
    )
    torch.manual_seed(11)
    policy = UAVBCPolicy(config)
    if head == "gaussian":
        with torch.no_grad():  # make the weights unlike a fresh init (bias the mean head)
            policy.actor.mean.bias.add_(torch.tensor([0.3, -0.2]))
    stats = {
        k: {s: torch.as_tensor(v, dtype=torch.float32) for s, v in d.items()}
        for k, d in VELOCITY_STATS.items()
    }
    pre, post = make_uav_bc_pre_post_processors(config, stats)
    for part in (policy, pre, post):
        part.save_pretrained(path)
    return path
