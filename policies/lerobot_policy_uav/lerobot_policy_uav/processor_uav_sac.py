"""Pre/post-processors of ``uav_sac`` (found by LeRobot as ``make_uav_sac_pre_post_processors``).

They are ``uav_bc``'s, step for step: the actor reads the same canonical inputs, so a policy
fine-tuned from a BC checkpoint keeps that checkpoint's processors (and velocity statistics).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from lerobot_policy_uav.configuration_uav_sac import UAVSACConfig
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors


def make_uav_sac_pre_post_processors(
    config: UAVSACConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The ``uav_sac`` pipelines: :func:`make_uav_bc_pre_post_processors` for its config."""
    return make_uav_bc_pre_post_processors(config, dataset_stats)
