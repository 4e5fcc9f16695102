"""Which dataset features each observation set feeds a ``uav_*`` policy, and how they are encoded.

A policy input arrives in one of two encodings and both give the same network input:

- the dataset's (``lerobot-train``): class maps are RGB palette images, float ``(B, 3, H, W)``
  in [0, 1], under ``observation.occupancy`` / ``observation.images.semantic``;
- the env's (``lerobot-eval``, ``uav-eval``): class maps are ids, ``(B, H, W)`` numbers, under
  ``observation.<env key>`` (``observation.semantic`` for the semantic image).

Whether an observation is batched is read from the depth line (in every set): ``(64,)`` is one
observation, ``(B, 64)`` a batch; the class maps' encoding then follows from their rank. The
canonical network inputs (:func:`encode_observation`), under the dataset keys, are:

- class images: one-hot float32 ``(B, C, H, W)`` (occupancy 4 classes, semantic 6); with
  ``map_pool=2`` the occupancy map instead gives each 2x2 block's class fractions,
  ``(B, 4, H/2, W/2)`` (exactly ``avg_pool2d`` of its one-hot, at a quarter of the size);
- semantic line: one-hot float32 ``(B, 6, 64)``;
- depth line: float32 ``(B, 64)`` divided by the sensor range (4 m);
- velocities: float32 ``(B, 3)`` (mean/std-normalised afterwards by LeRobot's normaliser);
- frontier guide (O7, O8): float32 ``(B, 3)`` as the env gives it, already in [-1, 1];
- with ``clearance_sectors=S > 0``, also the occupancy map's sector clearance, float32 ``(B, S)``
  in [0, 1] under ``observation.occupancy_clearance`` (:mod:`lerobot_policy_uav.clearance`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.feature_utils import dataset_to_policy_features
from torch import Tensor

from lerobot_policy_uav.clearance import (
    CLEARANCE_KEY,
    check_clearance_sectors,
    occupancy_clearance,
)
from uav_lerobot.data.features import (
    CLASS_IMAGE_PALETTES,
    OBSERVATION_FEATURES,
    dataset_features,
    red_channel_lookup,
)
from uav_lerobot.envs.observations import (
    ANGULAR_VELOCITY,
    DEPTH_LINE,
    FRONTIER_GUIDE,
    LINEAR_VELOCITY,
    NUM_CLASSES,
    OBSERVATION_SETS,
    OCCUPANCY,
    SEMANTIC,
    SEMANTIC_LINE,
    observation_space,
)

OBS_PREFIX = "observation."
InputKind = Literal["class_image", "class_line", "depth_line", "vector", "bounded_vector"]


@dataclass(frozen=True)
class InputSpec:
    """One policy input: its env key, dataset key, encoding and network-side shape."""

    env_key: str
    kind: InputKind
    #: ``(H, W)`` for class images, ``(length,)`` otherwise.
    shape: tuple[int, ...]
    num_classes: int = 0
    description: str = ""

    @property
    def dataset_key(self) -> str:
        """The LeRobot dataset feature key (``observation.images.semantic``...)."""
        return OBSERVATION_FEATURES[self.env_key]

    @property
    def env_feature_key(self) -> str:
        """The key ``lerobot-eval`` gives the env's observation: ``observation.<env key>``."""
        return OBS_PREFIX + self.env_key

    @property
    def is_image(self) -> bool:
        """Whether the input goes through a convolutional encoder."""
        return self.kind == "class_image"

    @property
    def flat_dim(self) -> int:
        """Width of a 1-D input once flattened (one-hot lines count ``classes x length``)."""
        if self.kind == "class_line":
            return self.num_classes * self.shape[0]
        return self.shape[0]


# Each input's encoding; its shape and classes are the env's (envs/observations.py).
_INPUTS: dict[str, tuple[InputKind, str]] = {
    OCCUPANCY: ("class_image", "egocentric occupancy map, one-hot agent/occupied/free/unknown"),
    SEMANTIC: ("class_image", "semantic image, one-hot 6 classes"),
    DEPTH_LINE: ("depth_line", "depth line (centre row), m / 4"),
    SEMANTIC_LINE: ("class_line", "semantic line (centre row), one-hot 6 classes"),
    LINEAR_VELOCITY: ("vector", "linear velocity, mean/std"),
    ANGULAR_VELOCITY: ("vector", "angular velocity, mean/std"),
    FRONTIER_GUIDE: ("bounded_vector", "frontier guide: cos, sin of its bearing, path length"),
}
_SPACE = observation_space(tuple(_INPUTS))
INPUT_SPECS: dict[str, InputSpec] = {
    key: InputSpec(key, kind, _SPACE[key].shape, NUM_CLASSES.get(key, 0), description)
    for key, (kind, description) in _INPUTS.items()
}
#: ``--policy.map_pool`` values: 1 feeds the occupancy map cell by cell, 2 as 2x2 blocks.
MAP_POOLS: tuple[int, ...] = (1, 2)


def network_shape(spec: InputSpec, map_pool: int = 1) -> tuple[int, ...]:
    """The shape of ``spec``'s canonical input without its class axis: the occupancy map's
    sides divided by ``map_pool``, every other input's own shape."""
    if spec.env_key != OCCUPANCY or map_pool == 1:
        return spec.shape
    return tuple(side // map_pool for side in spec.shape)


def check_map_pool(map_pool: int) -> None:
    """Raise ``ValueError`` unless ``map_pool`` is one of :data:`MAP_POOLS`."""
    if isinstance(map_pool, bool) or map_pool not in MAP_POOLS:
        raise ValueError(
            f"map_pool must be one of {', '.join(map(str, MAP_POOLS))}, got {map_pool!r}"
        )


#: Inputs normalised with dataset statistics (MEAN_STD); every other input has a fixed encoding.
NORMALISED_KINDS: frozenset[str] = frozenset({"vector"})


def input_specs(observations: str) -> tuple[InputSpec, ...]:
    """The inputs of observation set ``observations`` (``O1``..``O8``): images first, then the
    1-D inputs, each group in the set's order (the network's concatenation order)."""
    if observations not in OBSERVATION_SETS:
        raise ValueError(
            f"unknown observation set {observations!r}: use one of {', '.join(OBSERVATION_SETS)}"
        )
    specs = [INPUT_SPECS[k] for k in OBSERVATION_SETS[observations]]
    return tuple([s for s in specs if s.is_image] + [s for s in specs if not s.is_image])


def input_feature_keys(observations: str) -> tuple[str, ...]:
    """The dataset feature keys observation set ``observations`` reads."""
    return tuple(s.dataset_key for s in input_specs(observations))


def normalised_feature_keys(observations: str) -> tuple[str, ...]:
    """The dataset feature keys of ``observations`` that need MEAN_STD dataset statistics."""
    return tuple(s.dataset_key for s in input_specs(observations) if s.kind in NORMALISED_KINDS)


def sets_supported_by(feature_keys: set[str] | frozenset[str]) -> list[str]:
    """The observation sets whose every input is among ``feature_keys`` (dataset or env keys)."""
    return [
        name
        for name in OBSERVATION_SETS
        if all(
            s.dataset_key in feature_keys or s.env_feature_key in feature_keys
            for s in input_specs(name)
        )
    ]


def dataset_input_features() -> dict[str, PolicyFeature]:
    """LeRobot's ``PolicyFeature`` view of every uav-lerobot dataset feature (what
    ``lerobot-train`` derives from ``meta/info.json``), for building policies without a dataset."""
    return dataset_to_policy_features(dataset_features())


def dataset_policy_features() -> dict[str, dict[str, PolicyFeature]]:
    """``{"input_features": ..., "output_features": ...}`` of :func:`dataset_input_features`
    (the action is the output), as a ``uav_bc`` / ``uav_sac`` config takes them."""
    features = dataset_input_features()
    return {
        "input_features": {k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
        "output_features": {k: v for k, v in features.items() if v.type is FeatureType.ACTION},
    }


def _class_ids_from_palette(image: Tensor, env_key: str) -> Tensor:
    """``(B, 3, H, W)`` float palette image in [0, 1] -> ``(B, H, W)`` int64 class ids, read
    from the red channel alone (unique per class, ``red_channel_lookup``)."""
    palette = CLASS_IMAGE_PALETTES[OBSERVATION_FEATURES[env_key]]
    red = torch.round(image[:, 0].to(torch.float32) * 255.0)
    if red.numel() and (red.min() < 0 or red.max() > 255):
        raise ValueError(f"{env_key}: palette image values must lie in [0, 1]")
    lut = torch.from_numpy(red_channel_lookup(palette)).to(image.device)
    ids = lut[red.to(torch.int64)]
    if (ids < 0).any():
        raise ValueError(f"{env_key}: image holds colours outside the class palette")
    return ids


def _one_hot(ids: Tensor, num_classes: int) -> Tensor:
    """``(B, *S)`` integer ids -> ``(B, num_classes, *S)`` float32 one-hot, built channels-last
    (for images that is ``torch.channels_last`` memory, what the encoder's convs prefer)."""
    # A row lookup in the identity matrix: ~5x faster than scatter_ into zeros on a CPU.
    identity = torch.eye(num_classes, device=ids.device)
    return torch.nn.functional.embedding(ids.long(), identity).movedim(-1, 1)


@functools.lru_cache(maxsize=8)
def _block_fraction_table(num_classes: int, device: str) -> Tensor:
    """``(C**4, C)``: row ``a + C b + C^2 c + C^3 d`` holds the class fractions of a 2x2 block
    of ids ``a, b, c, d``."""
    codes = torch.arange(num_classes**4)
    digits = torch.stack([(codes // num_classes**k) % num_classes for k in range(4)])
    table = torch.nn.functional.one_hot(digits, num_classes).sum(0).to(torch.float32) / 4
    return table.to(device)


def _block_fractions(ids: Tensor, num_classes: int) -> Tensor:
    """``(B, H, W)`` integer ids -> ``(B, num_classes, H/2, W/2)`` float32 class fractions of
    each 2x2 block, channels-last: ``avg_pool2d(one_hot, 2)`` exactly, at a quarter of its
    cost, by looking each block's code up in :func:`_block_fraction_table`. uint8 ids of at most
    4 classes make uint8 codes (no int64 copy of the whole map)."""
    c = num_classes
    if not (ids.dtype == torch.uint8 and c**4 <= 256):
        ids = ids.long()
    b, h, w = ids.shape
    # Pairs of rows first, then pairs of columns: each step reads contiguous rows (about 3x
    # faster than four strided 2x2 slices).
    rows = ids.reshape(b, h // 2, 2, w)
    row_pairs = rows[:, :, 0].add(rows[:, :, 1], alpha=c * c).view(b, h // 2, w // 2, 2)
    code = row_pairs[..., 0].add(row_pairs[..., 1], alpha=c)
    table = _block_fraction_table(c, str(ids.device))
    return torch.nn.functional.embedding(code.long(), table).movedim(-1, 1)


def _class_ids_from_numbers(values: Tensor, spec: InputSpec) -> Tensor:
    """Class ids stored as numbers (any dtype) -> integer ids, checked to be integers in range:
    int64 from floats; integer dtypes (e.g. the replay buffer's uint8) skip the whole-number
    check and keep their dtype, which the encodings index with."""
    if values.dtype.is_floating_point:
        ids = torch.round(values.to(torch.float32))
        if not torch.equal(ids, values.to(torch.float32)):
            raise ValueError(f"{spec.env_key}: class ids must be whole numbers")
    else:
        ids = values
    if ids.numel() and (ids.min() < 0 or ids.max() >= spec.num_classes):
        raise ValueError(
            f"{spec.env_key}: class ids must lie in [0, {spec.num_classes - 1}], "
            f"got {ids.min().item():g}..{ids.max().item():g}"
        )
    return ids if not ids.dtype.is_floating_point else ids.to(torch.int64)


def _class_image_ids(value: Tensor, spec: InputSpec, batched: bool) -> Tensor:
    """A class image in either encoding -> ``(B, H, W)`` integer class ids."""
    h, w = spec.shape
    rank = value.dim() - int(batched)
    if rank == 3 and tuple(value.shape[-3:]) == (3, h, w):
        ids = _class_ids_from_palette(value if batched else value.unsqueeze(0), spec.env_key)
    elif rank == 2 and tuple(value.shape[-2:]) == (h, w):
        ids = _class_ids_from_numbers(value if batched else value.unsqueeze(0), spec)
    else:
        raise ValueError(
            f"{spec.env_key}: expected a palette image (3, {h}, {w}) or class ids ({h}, {w}), "
            f"{'with' if batched else 'without'} a batch dimension; got {tuple(value.shape)}"
        )
    return ids


def _encode_class_image(ids: Tensor, spec: InputSpec, map_pool: int) -> Tensor:
    if network_shape(spec, map_pool) != spec.shape:
        return _block_fractions(ids, spec.num_classes)
    return _one_hot(ids, spec.num_classes)


def _encode_vector(value: Tensor, spec: InputSpec, batched: bool) -> Tensor:
    expected = (spec.shape[0],)
    if tuple(value.shape[int(batched) :]) != expected or value.dim() != 1 + int(batched):
        raise ValueError(
            f"{spec.env_key}: expected shape {'(B, ' if batched else '('}{expected[0]}), "
            f"got {tuple(value.shape)}"
        )
    value = value if batched else value.unsqueeze(0)
    if spec.kind == "class_line":
        ids = _class_ids_from_numbers(value, spec)
        return _one_hot(ids, spec.num_classes)
    return value.to(torch.float32)


def _find_input(observation: Mapping[str, Any], spec: InputSpec) -> Any:
    """The value of ``spec`` in ``observation``, under its dataset key or its env key."""
    for key in (spec.dataset_key, spec.env_feature_key):
        if key in observation:
            return observation[key]
    raise KeyError(spec.dataset_key)


def encode_observation(
    observation: Mapping[str, Any],
    observations: str,
    depth_max_m: float,
    map_pool: int = 1,
    clearance_sectors: int = 0,
) -> dict[str, Tensor]:
    """The canonical network inputs of set ``observations`` from a dataset item/batch or an env
    observation/batch (see the module docstring), keyed by dataset feature key; ``map_pool=2``
    gives the occupancy map as 2x2-block class fractions, ``clearance_sectors=S`` adds the
    map's ``S``-sector clearance under :data:`~lerobot_policy_uav.clearance.CLEARANCE_KEY`.

    Raises ``KeyError`` naming the missing input and ``ValueError`` on a shape or a value that
    fits neither encoding."""
    check_map_pool(map_pool)
    check_clearance_sectors(clearance_sectors)
    specs = input_specs(observations)
    missing = [
        s
        for s in specs
        if s.dataset_key not in observation and s.env_feature_key not in observation
    ]
    if missing:
        names = ", ".join(f"{s.dataset_key!r} (env: {s.env_feature_key!r})" for s in missing)
        raise KeyError(
            f"uav policy with observations={observations} needs {names}; the observation has "
            f"{', '.join(sorted(observation)) or 'no keys'}"
        )
    depth = torch.as_tensor(_find_input(observation, INPUT_SPECS[DEPTH_LINE]))
    batched = depth.dim() == 2
    encoded: dict[str, Tensor] = {}
    for spec in specs:
        value = torch.as_tensor(_find_input(observation, spec))
        if spec.kind == "class_image":
            ids = _class_image_ids(value, spec, batched)
            encoded[spec.dataset_key] = _encode_class_image(ids, spec, map_pool)
            if spec.env_key == OCCUPANCY and clearance_sectors:
                encoded[CLEARANCE_KEY] = occupancy_clearance(ids, clearance_sectors)
        else:
            vector = _encode_vector(value, spec, batched)
            encoded[spec.dataset_key] = (
                vector / depth_max_m if spec.kind == "depth_line" else vector
            )
    return encoded
