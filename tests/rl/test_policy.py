"""A uav_bc checkpoint becomes a uav_sac policy with the same actions; uav_sac checkpoints load
through LeRobot's own API and fly in uav-eval."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot_policy_uav.loading import CheckpointMismatchError
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.modeling_uav_sac import UAVSACPolicy

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot
from uav_lerobot.rl.policy import act, env_batch, load_start_policy, new_policy


def _env_observations(observations: str, n: int = 6) -> dict[str, np.ndarray]:
    env = ExploreEnv(scene="tiny", observations=observations)
    obs, _ = env.reset(seed=3)
    frames = [obs]
    for _ in range(n - 1):
        frames.append(env.step(np.array([0.4, 0.7], np.float32))[0])
    return {k: np.stack([f[k] for f in frames]) for k in obs}


#: The thesis's network layout (the defaults before the CNN encoder).
THESIS_NETWORK = {"encoder": "convnext_gap", "map_pool": 1, "flat_features": 0}


@pytest.mark.parametrize("network", [{}, THESIS_NETWORK], ids=["cnn", "convnext_gap"])
@pytest.mark.parametrize("observations", ["O4", "O6"])
def test_bc_checkpoint_gives_a_sac_actor_with_bit_identical_actions(
    observations: str, network: dict, tmp_path: Path, make_bc_checkpoint
) -> None:
    path = make_bc_checkpoint(observations, tmp_path / "bc", **network)
    config = PreTrainedConfig.from_pretrained(path)
    bc = UAVBCPolicy.from_pretrained(path, config=config).eval()
    pre, post = make_pre_post_processors(config, pretrained_path=str(path))
    obs = _env_observations(observations)
    expected = post(bc.select_action(pre(env_batch(obs)))).numpy()

    bundle = load_start_policy(path, temperature=0.01, critic_layer_norm=False)
    assert bundle.policy.config.type == "uav_sac"
    assert bundle.policy.config.network_spec() == config.network_spec()
    np.testing.assert_array_equal(act(bundle, obs, stochastic=False), expected)
    assert bundle.policy.temperature.item() == pytest.approx(0.01)


def test_a_binned_bc_checkpoint_cannot_start_sac(tmp_path: Path, make_bc_checkpoint) -> None:
    path = make_bc_checkpoint("O4", tmp_path / "bc", head="bins")
    with pytest.raises(ValueError, match="head=bins checkpoint cannot start SAC"):
        load_start_policy(path, temperature=0.01, critic_layer_norm=False)


def test_uav_sac_checkpoint_loads_through_lerobot_and_flies_in_uav_eval(tmp_path: Path) -> None:
    small = {
        "feature_dim": 16,
        "hidden_dims": (32, 32),
        "encoder_dims": (8,),
        "encoder_depths": (1,),
    }
    bundle = new_policy("O4", 0.2, critic_layer_norm=True, network=small)
    for part in (bundle.policy, bundle.preprocessor, bundle.postprocessor):
        part.save_pretrained(tmp_path)
    config = PreTrainedConfig.from_pretrained(tmp_path)
    assert config.type == "uav_sac" and config.critic_layer_norm
    policy_cls = get_policy_class("uav_sac")
    assert policy_cls is UAVSACPolicy
    reloaded = policy_cls.from_pretrained(tmp_path, config=config)
    for key, value in bundle.policy.state_dict().items():
        assert torch.equal(reloaded.state_dict()[key], value), key

    obs = _env_observations("O4", n=1)
    pilot = load_checkpoint_pilot(tmp_path)
    env = ExploreEnv(scene="tiny", observations="O4")
    first, _ = env.reset(seed=3)
    action = pilot.act(env, first)
    np.testing.assert_array_equal(action, act(bundle, obs, stochastic=False)[0])


def _strip_config_fields(checkpoint: Path, names: tuple[str, ...]) -> None:
    """Rewrite ``config.json`` as a checkpoint saved before the fields ``names`` existed."""
    config_file = checkpoint / "config.json"
    saved = json.loads(config_file.read_text())
    config_file.write_text(json.dumps({k: v for k, v in saved.items() if k not in names}))


def test_a_checkpoint_from_before_the_encoder_fields_loads_as_the_convnext_it_holds(
    tmp_path: Path, make_bc_checkpoint
) -> None:
    path = make_bc_checkpoint("O4", tmp_path / "bc", **THESIS_NETWORK)
    obs = _env_observations("O4")
    expected = act(load_start_policy(path, 0.01, False), obs, stochastic=False)
    _strip_config_fields(path, ("encoder", "map_pool", "flat_features"))
    config = PreTrainedConfig.from_pretrained(path)
    assert config.encoder == "cnn"  # what LeRobot's parser alone would make of it
    bc = UAVBCPolicy.from_pretrained(path, config=config)
    assert (bc.config.encoder, bc.config.map_pool, bc.config.flat_features) == (
        "convnext_gap",
        1,
        0,
    )
    bundle = load_start_policy(path, 0.01, False)
    np.testing.assert_array_equal(act(bundle, obs, stochastic=False), expected)

    # A uav_sac checkpoint from then: its critics had their own encoder.
    sac = tmp_path / "sac"
    with_own = new_policy("O4", 0.2, False, {**THESIS_NETWORK, "shared_encoder": False})
    for part in (with_own.policy, with_own.preprocessor, with_own.postprocessor):
        part.save_pretrained(sac)
    _strip_config_fields(sac, ("encoder", "map_pool", "flat_features", "shared_encoder"))
    reloaded = UAVSACPolicy.from_pretrained(sac)
    assert reloaded.critic.encoder is not None and not reloaded.config.shared_encoder
    for key, value in with_own.policy.state_dict().items():
        assert torch.equal(reloaded.state_dict()[key], value), key


def test_a_cnn_checkpoint_from_before_map_pool_reads_its_map_cell_by_cell(
    tmp_path: Path, make_bc_checkpoint
) -> None:
    path = make_bc_checkpoint("O4", tmp_path / "bc", map_pool=1)
    obs = _env_observations("O4")
    expected = act(load_start_policy(path, 0.01, False), obs, stochastic=False)
    _strip_config_fields(path, ("map_pool",))
    for name in ("policy_preprocessor.json",):
        saved = json.loads((path / name).read_text())
        for step in saved["steps"]:
            step.get("config", {}).pop("map_pool", None)
        (path / name).write_text(json.dumps(saved))
    assert UAVBCPolicy.from_pretrained(path).config.map_pool == 1
    np.testing.assert_array_equal(
        act(load_start_policy(path, 0.01, False), obs, stochastic=False), expected
    )


def test_weights_that_do_not_fit_the_config_are_refused_in_one_line(
    tmp_path: Path, make_bc_checkpoint
) -> None:
    path = make_bc_checkpoint("O4", tmp_path / "bc", **THESIS_NETWORK)
    config_file = path / "config.json"
    saved = json.loads(config_file.read_text())
    config_file.write_text(json.dumps({**saved, "encoder": "cnn"}))
    with pytest.raises(CheckpointMismatchError) as refused:
        UAVBCPolicy.from_pretrained(path)
    message = str(refused.value)
    assert "\n" not in message and "encoder 'cnn'" in message and "missing" in message
    with pytest.raises(CheckpointMismatchError, match="encoder 'cnn'"):
        load_start_policy(path, 0.01, False)
