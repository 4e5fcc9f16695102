"""Pre/post-processors of ``uav_bc`` (found by LeRobot as ``make_uav_bc_pre_post_processors``).

Preprocessor: rename (LeRobot's, empty) -> device -> :class:`UAVObservationProcessorStep`
(dataset or env encoding -> canonical network inputs, batch dimension added when missing) ->
LeRobot's normaliser restricted to the velocities (MEAN_STD). Postprocessor: LeRobot's
unnormaliser (actions are IDENTITY: the tanh head already lands in the action box) -> cpu.
The LeRobot steps are kept under their registry names because ``lerobot-train
--policy.path=...`` overrides them by name.

LeRobot's normaliser silently skips a feature whose stats are missing; here the factory
refuses instead (:func:`check_normalisation_stats`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    DeviceProcessorStep,
    NormalizerProcessorStep,
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.factory import make_policy_processor_pipelines

from lerobot_policy_uav.clearance import CLEARANCE_KEY
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.observations import encode_observation, input_specs, network_shape

UAV_OBSERVATION_STEP = "uav_observation_processor"


@ProcessorStepRegistry.register(name=UAV_OBSERVATION_STEP)
@dataclass
class UAVObservationProcessorStep(ObservationProcessorStep):
    """Dataset items/batches or env observations -> the canonical inputs of an observation set
    (one-hot class maps, depth line / ``depth_max_m``, velocities as float32), under the dataset
    keys; the env's alias keys (``observation.semantic``) are replaced. Other keys pass through.
    ``map_pool=2`` gives the occupancy map as 2x2-block class fractions (a processor saved
    without the field encodes cell by cell, as it did then); ``clearance_sectors=S`` adds the
    map's sector clearance (none when saved without the field)."""

    observations: str = "O4"
    depth_max_m: float = 4.0
    map_pool: int = 1
    clearance_sectors: int = 0

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        """Encode the set's inputs (:func:`lerobot_policy_uav.observations.encode_observation`)."""
        encoded = encode_observation(
            observation,
            self.observations,
            self.depth_max_m,
            self.map_pool,
            self.clearance_sectors,
        )
        for spec in input_specs(self.observations):
            observation.pop(spec.env_feature_key, None)
        observation.update(encoded)
        return observation

    def get_config(self) -> dict[str, Any]:
        """What ``policy_preprocessor.json`` stores for this step."""
        return {
            "observations": self.observations,
            "depth_max_m": self.depth_max_m,
            "map_pool": self.map_pool,
            "clearance_sectors": self.clearance_sectors,
        }

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        """The set's observation features take their canonical (one-hot) shapes."""
        observation = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        for spec in input_specs(self.observations):
            old = observation.pop(spec.env_feature_key, None) or observation.get(spec.dataset_key)
            if old is None:
                continue
            own = network_shape(spec, self.map_pool)
            shape = (spec.num_classes, *own) if spec.num_classes else own
            observation[spec.dataset_key] = PolicyFeature(type=old.type, shape=shape)
        if self.clearance_sectors:
            observation[CLEARANCE_KEY] = PolicyFeature(
                type=FeatureType.STATE, shape=(self.clearance_sectors,)
            )
        return {**features, PipelineFeatureType.OBSERVATION: observation}


def check_normalisation_stats(
    config: UAVBCConfig, dataset_stats: Mapping[str, Mapping[str, Any]] | None
) -> dict[str, dict[str, Any]]:
    """The mean/std stats of the config's normalised inputs, checked: every key present, with
    ``mean`` and ``std`` of the feature's shape. ``ValueError`` otherwise (LeRobot would skip
    normalisation silently)."""
    needed = config.normalised_keys
    if not needed:
        return {}
    if not dataset_stats:
        raise ValueError(
            f"uav_bc observations={config.observations} normalises {', '.join(needed)} with "
            "dataset mean/std, but no dataset stats were given"
        )
    picked: dict[str, dict[str, Any]] = {}
    for key in needed:
        stats = dataset_stats.get(key)
        if stats is None:
            raise ValueError(
                f"uav_bc: no dataset stats for '{key}' (needed for MEAN_STD); stats exist for "
                f"{', '.join(sorted(dataset_stats))}"
            )
        absent = [s for s in ("mean", "std") if s not in stats]
        if absent:
            raise ValueError(f"uav_bc: stats of '{key}' lack {', '.join(absent)}")
        shape = tuple(torch.as_tensor(stats["mean"]).shape)
        expected = tuple(
            next(s.shape for s in input_specs(config.observations) if s.dataset_key == key)
        )
        if shape != expected or tuple(torch.as_tensor(stats["std"]).shape) != expected:
            raise ValueError(
                f"uav_bc: stats of '{key}' have shape {shape}, the feature has {expected}"
            )
        picked[key] = {"mean": stats["mean"], "std": stats["std"]}
    return picked


def make_uav_bc_pre_post_processors(
    config: UAVBCConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The ``uav_bc`` pipelines (module docstring); ``ValueError`` if the velocities of the
    observation set have no usable stats in ``dataset_stats``."""
    stats = check_normalisation_stats(config, dataset_stats)
    features = {**(config.input_features or {}), **(config.output_features or {})}
    return make_policy_processor_pipelines(
        input_steps=[
            RenameObservationsProcessorStep(rename_map={}),
            DeviceProcessorStep(device=config.device),
            UAVObservationProcessorStep(
                observations=config.observations,
                depth_max_m=config.depth_max_m,
                map_pool=config.map_pool,
                clearance_sectors=config.clearance_sectors,
            ),
            NormalizerProcessorStep(
                features=features,
                norm_map=config.normalization_mapping,
                stats=stats,
                eps=config.velocity_std_eps,
                normalize_observation_keys=set(config.normalised_keys),
            ),
        ],
        output_steps=[
            UnnormalizerProcessorStep(
                features=config.output_features or {}, norm_map=config.normalization_mapping
            ),
            DeviceProcessorStep(device="cpu"),
        ],
    )
