"""``uav_bc`` config: plugin registration, missing-feature messages, strict normalisation stats."""

from __future__ import annotations

import json

import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_policy_config, make_pre_post_processors
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

VELOCITY_STATS = {
    k: {"mean": torch.zeros(3), "std": torch.ones(3)}
    for k in ("observation.linear_velocity", "observation.angular_velocity")
}


def test_lerobot_resolves_the_plugin_by_name(make_config) -> None:
    assert "uav_bc" in PreTrainedConfig.get_known_choices()
    assert isinstance(make_policy_config("uav_bc", device="cpu"), UAVBCConfig)
    assert get_policy_class("uav_bc") is UAVBCPolicy
    config = make_config("O4")
    config.validate_features()
    pre, post = make_pre_post_processors(config, dataset_stats=None)
    names = [type(s).__name__ for s in pre.steps]
    assert names == [
        "RenameObservationsProcessorStep",
        "DeviceProcessorStep",
        "UAVObservationProcessorStep",
        "NormalizerProcessorStep",
    ]
    assert [type(s).__name__ for s in post.steps] == [
        "UnnormalizerProcessorStep",
        "DeviceProcessorStep",
    ]


def test_defaults_follow_the_thesis() -> None:
    config = UAVBCConfig(device="cpu")
    assert config.observations == "O4"
    optimizer = config.get_optimizer_preset()
    assert (optimizer.type, optimizer.lr) == ("adam", 1e-4)
    assert config.get_scheduler_preset() is None
    assert config.push_to_hub is False
    assert config.sample_actions is False


@pytest.mark.parametrize(
    ("encoder", "dims", "map_pool"), [("cnn", (32, 64), 2), ("convnext_gap", (16, 32, 64), 1)]
)
def test_each_encoder_brings_its_own_widths_and_map_input_into_the_config(
    encoder: str, dims: tuple[int, ...], map_pool: int, tmp_path
) -> None:
    config = UAVBCConfig(device="cpu", encoder=encoder)
    assert (tuple(config.encoder_dims), config.map_pool) == (dims, map_pool)
    config._save_pretrained(tmp_path)  # config.json holds the network, not "the default"
    saved = json.loads((tmp_path / "config.json").read_text())
    assert (tuple(saved["encoder_dims"]), saved["map_pool"]) == (dims, map_pool)
    given = UAVBCConfig(device="cpu", encoder=encoder, encoder_dims=(8, 16, 32), map_pool=2)
    assert (tuple(given.encoder_dims), given.map_pool) == ((8, 16, 32), 2)


def test_unknown_observation_set_is_refused() -> None:
    with pytest.raises(ValueError, match="--policy.observations='O9': use one of O1, O2"):
        UAVBCConfig(observations="O9", device="cpu")


def test_missing_feature_names_the_key_the_set_and_the_usable_sets(make_config) -> None:
    config = make_config("O6", drop=("observation.semantic_line",))
    with pytest.raises(ValueError) as error:
        UAVBCPolicy(config)
    message = str(error.value)
    assert "--policy.observations=O6" in message
    assert "'observation.semantic_line' (semantic line" in message
    assert "which the dataset lacks" in message
    assert "Sets it supports: O1, O2, O3, O5." in message


def test_missing_velocities_are_named(make_config) -> None:
    drop = ("observation.linear_velocity", "observation.angular_velocity")
    with pytest.raises(ValueError, match="'observation.linear_velocity'.*'observation.angular_"):
        make_config("O2", drop=drop).validate_features()
    make_config("O1", drop=drop).validate_features()  # O1 does not read them


def test_input_features_are_narrowed_to_the_set(make_config) -> None:
    config = make_config("O3")
    UAVBCPolicy(config)
    assert list(config.input_features) == [
        "observation.occupancy",
        "observation.images.semantic",
        "observation.depth_line",
    ]


@pytest.mark.parametrize(
    ("stats", "message"),
    [
        (None, "no dataset stats were given"),
        (
            {"observation.linear_velocity": VELOCITY_STATS["observation.linear_velocity"]},
            "no dataset stats for 'observation.angular_velocity'",
        ),
        ({**VELOCITY_STATS, "observation.angular_velocity": {"mean": torch.zeros(3)}}, "lack std"),
        (
            {
                **VELOCITY_STATS,
                "observation.angular_velocity": {"mean": torch.zeros(1), "std": torch.ones(1)},
            },
            r"have shape \(1,\), the feature has \(3,\)",
        ),
    ],
)
def test_velocity_sets_refuse_missing_or_mismatched_stats(make_config, stats, message) -> None:
    config = make_config("O6")
    config.validate_features()
    with pytest.raises(ValueError, match=message):
        make_uav_bc_pre_post_processors(config, stats)
    make_uav_bc_pre_post_processors(config, VELOCITY_STATS)


def test_sets_without_velocities_need_no_stats(make_config) -> None:
    config = make_config("O4")
    config.validate_features()
    pre, _ = make_uav_bc_pre_post_processors(config, None)
    assert pre.steps[-1].normalize_observation_keys == set()
