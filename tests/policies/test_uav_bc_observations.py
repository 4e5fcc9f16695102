"""``uav_bc`` inputs: which features each set wires, and the dataset / env encodings giving the
same network inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.envs.utils import preprocess_observation
from lerobot_policy_uav.networks import ENCODERS, UAVEncoder, UAVNetworkSpec
from lerobot_policy_uav.observations import (
    MAP_POOLS,
    check_map_pool,
    encode_observation,
    input_feature_keys,
)
from lerobot_policy_uav.processor_uav_bc import (
    UAVObservationProcessorStep,
    make_uav_bc_pre_post_processors,
)

OCC, SEM = "observation.occupancy", "observation.images.semantic"
DLINE, SLINE = "observation.depth_line", "observation.semantic_line"
VELS = ("observation.linear_velocity", "observation.angular_velocity")
GUIDE = "observation.frontier_guide"

EXPECTED = {
    # set: (input feature keys, encoder image input channels, encoder output width)
    "O1": ({OCC, DLINE}, {OCC: 4}, 128 + 64),
    "O2": ({OCC, DLINE, *VELS}, {OCC: 4}, 128 + 64 + 6),
    "O3": ({OCC, DLINE, SEM}, {OCC: 4, SEM: 6}, 2 * 128 + 64),
    "O4": ({OCC, DLINE, SLINE}, {OCC: 4}, 128 + 64 + 6 * 64),
    "O5": ({OCC, DLINE, SEM, *VELS}, {OCC: 4, SEM: 6}, 2 * 128 + 64 + 6),
    "O6": ({OCC, DLINE, SLINE, *VELS}, {OCC: 4}, 128 + 64 + 6 * 64 + 6),
    "O7": ({OCC, DLINE, SLINE, GUIDE}, {OCC: 4}, 128 + 64 + 6 * 64 + 3),
    "O8": ({OCC, DLINE, SLINE, *VELS, GUIDE}, {OCC: 4}, 128 + 64 + 6 * 64 + 6 + 3),
}
SETS = tuple(EXPECTED)


@pytest.mark.parametrize("map_pool", MAP_POOLS)
@pytest.mark.parametrize("encoder_name", ENCODERS)
@pytest.mark.parametrize("flat_features", [0, 64])
@pytest.mark.parametrize("observations", SETS)
def test_each_set_wires_exactly_its_inputs(
    observations: str, flat_features: int, encoder_name: str, map_pool: int, make_config
) -> None:
    keys, channels, width = EXPECTED[observations]
    config = make_config(observations)
    config.validate_features()
    assert set(config.input_features) == keys
    assert set(input_feature_keys(observations)) == keys
    spec = UAVNetworkSpec(
        observations, encoder_name, flat_features=flat_features, map_pool=map_pool
    )
    encoder = UAVEncoder(spec)
    if flat_features:  # the 1-D inputs leave the projection flat_features wide
        width = 128 * len(channels) + flat_features
    assert encoder.input_channels == channels
    assert encoder.output_dim == width
    stems = {s.dataset_key: encoder.images[s.env_key].stem for s in encoder.inputs if s.is_image}
    assert {k: stem.in_channels for k, stem in stems.items()} == channels
    batch = encode_observation(
        {
            OCC: torch.zeros(2, 64, 64),
            SEM: torch.zeros(2, 48, 64),
            DLINE: torch.ones(2, 64),
            SLINE: torch.zeros(2, 64),
            **{k: torch.zeros(2, 3) for k in (*VELS, GUIDE)},
        },
        observations,
        depth_max_m=4.0,
        map_pool=map_pool,
    )
    assert set(batch) == keys
    assert batch[OCC].shape == (2, 4, 64 // map_pool, 64 // map_pool)
    assert encoder(batch).shape == (2, width)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), batch=st.integers(1, 3))
def test_a_pooled_map_holds_the_class_fractions_of_each_2x2_block(seed: int, batch: int) -> None:
    # The law: map_pool=2 is the 2x2 average pool of the cell-by-cell one-hot, exactly, for
    # ids and palette images alike; and it is channels-last, as the encoder's convs want it.
    rng = np.random.default_rng(seed)
    observation = {
        OCC: torch.from_numpy(rng.integers(0, 4, (batch, 64, 64)).astype(np.uint8)),
        DLINE: torch.ones(batch, 64),
        SLINE: torch.zeros(batch, 64),
    }
    cells = encode_observation(observation, "O4", 4.0)[OCC]
    pooled = encode_observation(observation, "O4", 4.0, map_pool=2)[OCC]
    assert torch.equal(pooled, torch.nn.functional.avg_pool2d(cells, 2))
    assert pooled.is_contiguous(memory_format=torch.channels_last)
    assert torch.equal(pooled.sum(1), torch.ones(batch, 32, 32))


@pytest.mark.parametrize("bad", [0, 3, 4, True])
def test_map_pool_other_than_1_or_2_is_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="map_pool must be one of 1, 2"):
        check_map_pool(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="map_pool"):
        UAVNetworkSpec(map_pool=bad)  # type: ignore[arg-type]


def _dataset_batch(env_frames, indices: list[int]) -> dict:
    items = [env_frames.dataset[i] for i in indices]
    return {k: torch.stack([it[k] for it in items]) for k in items[0] if k.startswith("obs")}


def _env_batch(env_frames, indices: list[int]) -> dict:
    """What lerobot-eval feeds from a vector env: batched arrays as ``observation.<key>``."""
    stacked = {
        k: np.stack([env_frames.observations[i][k] for i in indices])
        for k in env_frames.observations[0]
    }
    return preprocess_observation(stacked)


@pytest.mark.parametrize("observations", SETS)
def test_dataset_frame_and_env_observation_give_identical_network_inputs(
    observations: str, env_frames, make_config
) -> None:
    config = make_config(observations)
    config.validate_features()
    stats = env_frames.dataset.meta.stats
    pre, _ = make_uav_bc_pre_post_processors(config, stats)
    indices = [0, 3, 5]
    from_dataset = pre(_dataset_batch(env_frames, indices))
    from_env = pre(_env_batch(env_frames, indices))
    if SEM in EXPECTED[observations][0]:  # the env alias became the dataset key
        assert "observation.semantic" not in from_env
    for key in EXPECTED[observations][0]:
        assert from_dataset[key].dtype == torch.float32
        assert torch.equal(from_dataset[key], from_env[key]), key
    # One unbatched dataset item (LeRobotDataset[i]) and one unbatched env observation too.
    item = env_frames.dataset[3]
    raw_env = {
        f"observation.{k}": torch.from_numpy(np.asarray(v))
        for k, v in env_frames.observations[3].items()
    }
    single_ds, single_env = pre(item), pre(raw_env)
    for key in EXPECTED[observations][0]:
        assert torch.equal(single_ds[key], from_dataset[key][1:2]), key
        assert torch.equal(single_env[key], from_dataset[key][1:2]), key


def test_one_hot_inputs_match_the_env_ids(env_frames) -> None:
    env_obs = env_frames.observations[2]
    encoded = encode_observation(_dataset_batch(env_frames, [2]), "O5", depth_max_m=4.0)
    occupancy = encoded[OCC][0]
    assert occupancy.shape == (4, 64, 64)
    assert torch.equal(occupancy.argmax(0), torch.from_numpy(env_obs["occupancy"]).long())
    assert torch.equal(occupancy.sum(0), torch.ones(64, 64))
    semantic = encoded[SEM][0]
    assert torch.equal(semantic.argmax(0), torch.from_numpy(env_obs["semantic"]).long())
    line = encode_observation(_dataset_batch(env_frames, [2]), "O4", depth_max_m=4.0)[SLINE][0]
    assert line.shape == (6, 64)
    assert torch.equal(line.argmax(0), torch.from_numpy(env_obs["semantic_line"]).long())
    torch.testing.assert_close(encoded[DLINE][0], torch.from_numpy(env_obs["depth_line"]) / 4.0)


def test_velocities_are_standardised_and_the_rest_is_not(env_frames, make_config) -> None:
    config = make_config("O6")
    config.validate_features()
    stats = env_frames.dataset.meta.stats
    pre, _ = make_uav_bc_pre_post_processors(config, stats)
    raw = _env_batch(env_frames, [1, 4])
    out = pre(raw)
    key = VELS[0]
    mean, std = (torch.as_tensor(stats[key][s], dtype=torch.float32) for s in ("mean", "std"))
    torch.testing.assert_close(out[key], (raw[key] - mean) / (std + config.velocity_std_eps))
    assert torch.equal(out[DLINE], raw[DLINE] / 4.0)


def test_the_frontier_guide_reaches_the_network_as_the_env_gives_it(
    env_frames, make_config
) -> None:
    config = make_config("O7")
    config.validate_features()
    pre, _ = make_uav_bc_pre_post_processors(config, env_frames.dataset.meta.stats)
    raw = _env_batch(env_frames, [1, 4])
    assert torch.equal(pre(raw)[GUIDE], raw[GUIDE])
    assert raw[GUIDE].abs().max() <= 1.0


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (torch.full((1, 3, 64, 64), 0.3), "outside the class palette"),
        (torch.full((1, 64, 64), 7.0), r"must lie in \[0, 3\]"),
        (torch.full((1, 64, 64), 1.5), "whole numbers"),
        (torch.zeros(1, 32, 32), r"expected a palette image \(3, 64, 64\) or class ids"),
    ],
)
def test_bad_class_maps_are_refused(value: torch.Tensor, message: str) -> None:
    batch = {OCC: value, DLINE: torch.ones(1, 64), SLINE: torch.zeros(1, 64)}
    with pytest.raises(ValueError, match=message):
        encode_observation(batch, "O4", depth_max_m=4.0)


def test_missing_input_is_named() -> None:
    with pytest.raises(KeyError, match="observation.semantic_line"):
        encode_observation({OCC: torch.zeros(1, 64, 64), DLINE: torch.ones(1, 64)}, "O4", 4.0)


def test_processor_step_reports_the_one_hot_feature_shapes() -> None:
    step = UAVObservationProcessorStep(observations="O5")
    features = {
        PipelineFeatureType.OBSERVATION: {
            OCC: PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
            "observation.semantic": PolicyFeature(FeatureType.VISUAL, (48, 64)),
            DLINE: PolicyFeature(FeatureType.STATE, (64,)),
            "observation.pose": PolicyFeature(FeatureType.STATE, (4,)),
        }
    }
    out = step.transform_features(features)[PipelineFeatureType.OBSERVATION]
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        OCC: (4, 64, 64),
        SEM: (6, 48, 64),
        DLINE: (64,),
        "observation.pose": (4,),
    }


def test_a_pooling_processor_step_reports_the_pooled_map_and_saves_its_setting() -> None:
    step = UAVObservationProcessorStep(observations="O3", map_pool=2)
    features = {
        PipelineFeatureType.OBSERVATION: {
            OCC: PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
            "observation.semantic": PolicyFeature(FeatureType.VISUAL, (48, 64)),
        }
    }
    out = step.transform_features(features)[PipelineFeatureType.OBSERVATION]
    assert {k: tuple(v.shape) for k, v in out.items()} == {OCC: (4, 32, 32), SEM: (6, 48, 64)}
    assert step.get_config()["map_pool"] == 2
    # A processor saved before the setting existed encodes cell by cell, as it did then.
    saved = {k: v for k, v in step.get_config().items() if k != "map_pool"}
    assert UAVObservationProcessorStep(**saved).map_pool == 1


def test_a_new_config_pools_the_map_and_its_processor_follows(make_config) -> None:
    config = make_config("O4")
    assert config.map_pool == 2
    preprocessor, _ = make_uav_bc_pre_post_processors(config)
    steps = [s for s in preprocessor.steps if isinstance(s, UAVObservationProcessorStep)]
    assert [s.map_pool for s in steps] == [2]
