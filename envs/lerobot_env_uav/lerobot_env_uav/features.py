"""LeRobot features of the exploration env, derived from the dataset schema.

``features`` are keyed by env observation key (plus ``action``) and carry the dataset's feature
type and shape, so ``env_to_policy_features(config)`` equals ``dataset_to_policy_features`` of
the same keys of a recorded dataset. ``features_map`` maps each env key to its dataset key.
"""

from __future__ import annotations

from collections.abc import Sequence

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STR

from uav_lerobot.data.features import OBSERVATION_FEATURES, dataset_features

_VISUAL_DTYPES = ("image", "video")


def env_features(keys: Sequence[str]) -> dict[str, PolicyFeature]:
    """``EnvConfig.features`` for the env observation ``keys``: dataset type and shape, and the
    2-D action."""
    schema = dataset_features()
    features: dict[str, PolicyFeature] = {}
    for key in keys:
        spec = schema[OBSERVATION_FEATURES[key]]
        kind = FeatureType.VISUAL if spec["dtype"] in _VISUAL_DTYPES else FeatureType.STATE
        features[key] = PolicyFeature(type=kind, shape=tuple(spec["shape"]))
    features[ACTION] = PolicyFeature(type=FeatureType.ACTION, shape=tuple(schema[ACTION]["shape"]))
    return features


def env_features_map(keys: Sequence[str]) -> dict[str, str]:
    """``EnvConfig.features_map``: env observation key -> dataset feature key, and ``action``."""
    return {**{key: OBSERVATION_FEATURES[key] for key in keys}, ACTION: ACTION}


def observation_rename_map(keys: Sequence[str]) -> dict[str, str]:
    """Keys LeRobot's ``preprocess_observation`` produces (``observation.<env key>``) that are
    not the dataset key -> the dataset key (``observation.depth`` -> ``observation.images.depth``,
    ``observation.semantic`` -> ``observation.images.semantic``)."""
    renames = {f"{OBS_STR}.{key}": OBSERVATION_FEATURES[key] for key in keys}
    return {src: dst for src, dst in renames.items() if src != dst}
