"""End to end (slow): real ``uav-record`` data, real ``lerobot-train --policy.type=uav_bc``, and
the checkpoint flying a real env observation after a reload."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.import_utils import register_third_party_plugins

import uav_lerobot.envs  # noqa: F401  (registers the gym id)

pytestmark = pytest.mark.slow


def test_lerobot_train_lowers_the_bc_loss_and_writes_a_checkpoint(uav_bc_training_run) -> None:
    losses = uav_bc_training_run.losses()
    assert [s for s, _ in losses] == list(range(5, uav_bc_training_run.steps + 1, 5))
    assert losses[-1][1] < losses[0][1], losses
    assert "l1_forward:" in uav_bc_training_run.log and "l1_yaw:" in uav_bc_training_run.log
    folder = uav_bc_training_run.pretrained_model
    for name in (
        "config.json",
        "model.safetensors",
        "train_config.json",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    ):
        assert (folder / name).is_file(), name


def test_the_checkpoint_reloads_and_flies_env_observations(trained_uav_bc_checkpoint: Path) -> None:
    register_third_party_plugins()  # what lerobot-eval does: imports lerobot_policy_uav
    config = PreTrainedConfig.from_pretrained(trained_uav_bc_checkpoint)
    assert (config.type, config.observations) == ("uav_bc", "O4")
    policy = get_policy_class(config.type).from_pretrained(trained_uav_bc_checkpoint, config=config)
    pre, post = make_pre_post_processors(config, pretrained_path=str(trained_uav_bc_checkpoint))
    env = gym.make("uav_lerobot/Explore-v0", scene="tiny", observations="O4")
    obs, _ = env.reset(seed=1)
    batch = preprocess_observation({k: v[None] for k, v in obs.items()})
    first = post(policy.select_action(pre(dict(batch))))
    again = post(policy.select_action(pre(dict(batch))))
    env.step(first[0].numpy())
    env.close()
    assert torch.equal(first, again)
    assert first.shape == (1, 2)
    assert 0.0 <= first[0, 0] <= 1.0 and -1.0 <= first[0, 1] <= 1.0
    assert np.isfinite(first.numpy()).all()
