"""A ``uav_bc`` checkpoint pushed to the (loopback) Hub and pulled back acts the same."""

from __future__ import annotations

import torch
from huggingface_hub import HfApi
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

from uav_lerobot.testing import HubServer

REPO_ID = "tester/uav_bc_o6"
STATS = {
    k: {"mean": torch.full((3,), 0.1), "std": torch.full((3,), 0.5)}
    for k in ("observation.linear_velocity", "observation.angular_velocity")
}


def test_push_to_hub_then_from_pretrained_reproduces_actions(hub_env: HubServer, make_config):
    torch.manual_seed(0)
    policy = UAVBCPolicy(make_config("O6")).eval()
    pre, post = make_uav_bc_pre_post_processors(policy.config, STATS)
    observation = {
        "observation.occupancy": torch.randint(0, 4, (2, 64, 64)).float(),
        "observation.depth_line": 4 * torch.rand(2, 64),
        "observation.semantic_line": torch.randint(0, 6, (2, 64)).float(),
        "observation.linear_velocity": torch.randn(2, 3),
        "observation.angular_velocity": torch.randn(2, 3),
    }
    expected = post(policy.select_action(pre(dict(observation))))

    policy.push_to_hub(REPO_ID)
    pre.push_to_hub(REPO_ID)
    post.push_to_hub(REPO_ID)
    files = set(HfApi(endpoint=hub_env.url).list_repo_files(REPO_ID))
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= files
    assert any(f.endswith("normalizer_processor.safetensors") for f in files)

    config = PreTrainedConfig.from_pretrained(REPO_ID)
    pulled = get_policy_class(config.type).from_pretrained(REPO_ID, config=config)
    pre2, post2 = make_pre_post_processors(config, pretrained_path=REPO_ID)
    assert torch.equal(post2(pulled.select_action(pre2(dict(observation)))), expected)
