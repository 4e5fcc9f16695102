"""Building the ``uav_sac`` policy a run trains, and feeding it env observations.

- From a ``uav_bc`` checkpoint: a ``uav_sac`` config with the BC config's every field (so the
  actor has exactly the BC network), the BC actor's weights, new critics and temperature, and
  the BC checkpoint's own pre/post-processors (and so its velocity statistics).
- From a ``uav_sac`` checkpoint: everything as saved (continuing a fine-tuned policy).
- From scratch: a new ``uav_sac`` policy for an observation set; its processors get the
  velocity statistics of the prefill transitions when the set has velocities.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import make_pre_post_processors
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.configuration_uav_sac import UAVSACConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.modeling_uav_sac import UAVSACPolicy
from lerobot_policy_uav.observations import dataset_policy_features, normalised_feature_keys
from lerobot_policy_uav.processor_uav_sac import make_uav_sac_pre_post_processors

from uav_lerobot.evaluation.checkpoint import read_checkpoint_config

OBS_PREFIX = "observation."


@dataclass
class PolicyBundle:
    """A policy with the pipelines that feed it and read its actions."""

    policy: UAVSACPolicy
    preprocessor: Any
    postprocessor: Any

    @property
    def observations(self) -> str:
        """The policy's observation set (``O1``..``O8``)."""
        return self.policy.config.observations


def _sac_config_from_bc(
    bc: UAVBCConfig, temperature: float, layer_norm: bool, shared_encoder: bool
) -> UAVSACConfig:
    kwargs = {f.name: getattr(bc, f.name) for f in fields(UAVBCConfig) if f.init}
    return UAVSACConfig(
        **kwargs,
        temperature_init=temperature,
        critic_layer_norm=layer_norm,
        shared_encoder=shared_encoder,
    )


def load_start_policy(
    path: str | Path,
    temperature: float,
    critic_layer_norm: bool,
    device: str = "cpu",
    shared_encoder: bool = True,
) -> PolicyBundle:
    """The policy a fine-tuning run starts from: a ``uav_bc`` checkpoint's actor inside a new
    ``uav_sac`` policy (whose critics read the actor's encoder with ``shared_encoder``), or a
    ``uav_sac`` checkpoint as saved (see the module docstring)."""
    path = Path(path)
    policy_type = read_checkpoint_config(path)["type"]
    config = PreTrainedConfig.from_pretrained(path)
    config.device = device
    if policy_type == "uav_bc":
        bc = UAVBCPolicy.from_pretrained(path, config=config)
        policy = UAVSACPolicy(
            _sac_config_from_bc(config, temperature, critic_layer_norm, shared_encoder)
        )
        policy.actor.load_state_dict(bc.actor.state_dict())
    else:
        policy = UAVSACPolicy.from_pretrained(path, config=config)
    overrides = {"device_processor": {"device": device}}
    pre, post = make_pre_post_processors(
        config,
        pretrained_path=str(path),
        preprocessor_overrides=overrides,
    )
    return PolicyBundle(policy.to(device), pre, post)


def new_policy(
    observations: str,
    temperature: float,
    critic_layer_norm: bool,
    network: Mapping[str, Any],
    velocity_stats: Mapping[str, Mapping[str, np.ndarray]] | None = None,
    device: str = "cpu",
) -> PolicyBundle:
    """A freshly initialised ``uav_sac`` policy for ``observations`` (network fields of
    ``uav_sac`` in ``network``, e.g. ``encoder``, ``shared_encoder``, ``feature_dim``,
    ``hidden_dims``, ``encoder_dims``, ``encoder_depths``; the rest take their defaults)."""
    config = UAVSACConfig(
        observations=observations,
        temperature_init=temperature,
        critic_layer_norm=critic_layer_norm,
        device=device,
        **dataset_policy_features(),
        **{k: tuple(v) if isinstance(v, list | tuple) else v for k, v in network.items()},
    )
    policy = UAVSACPolicy(config)
    stats = {
        key: {name: torch.as_tensor(value) for name, value in entry.items()}
        for key, entry in (velocity_stats or {}).items()
    }
    pre, post = make_uav_sac_pre_post_processors(config, dataset_stats=stats)
    return PolicyBundle(policy.to(device), pre, post)


def velocity_statistics(
    buffer_obs: Mapping[str, np.ndarray], observations: str, rows: int
) -> dict[str, dict[str, np.ndarray]]:
    """Mean/std of the velocity inputs of ``observations`` over the first ``rows`` stored
    observations (what the preprocessor normalises with, for a policy trained from scratch)."""
    stats = {}
    for dataset_key in normalised_feature_keys(observations):
        env_key = dataset_key.removeprefix(OBS_PREFIX)
        values = buffer_obs[env_key][:rows].astype(np.float64)
        stats[dataset_key] = {
            "mean": values.mean(axis=0).astype(np.float32),
            "std": values.std(axis=0).astype(np.float32),
        }
    return stats


def env_batch(obs: Mapping[str, np.ndarray], device: str = "cpu") -> dict[str, torch.Tensor]:
    """A batched env observation as ``observation.<key>`` float32 tensors (the env encoding
    that the ``uav_*`` preprocessors take)."""
    return {
        OBS_PREFIX + key: torch.from_numpy(np.asarray(value, dtype=np.float32)).to(device)
        for key, value in obs.items()
    }


def encode(bundle: PolicyBundle, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The preprocessor's canonical network inputs of an env-encoded batch."""
    return bundle.preprocessor(dict(batch))


def encode_transitions(bundle: PolicyBundle, batch: dict[str, Any]) -> dict[str, Any]:
    """A replay batch with ``observation`` and ``next_observation`` replaced by their canonical
    network inputs (the ``observation.*`` keys). Both go through the preprocessor in one pass
    (stacked along the batch, then split into views): the same tensors as two calls of
    :func:`encode`, at half the pipeline's per-call cost, each encoding kernel run once on
    twice the rows."""
    obs, next_obs = batch["observation"], batch["next_observation"]
    rows = next(iter(obs.values())).shape[0]
    encoded = encode(bundle, {k: torch.cat([obs[k], next_obs[k]]) for k in obs})
    both = {k: v for k, v in encoded.items() if k.startswith(OBS_PREFIX)}
    return {
        **batch,
        "observation": {k: v[:rows] for k, v in both.items()},
        "next_observation": {k: v[rows:] for k, v in both.items()},
    }


@torch.no_grad()
def act(
    bundle: PolicyBundle, obs: Mapping[str, np.ndarray], stochastic: bool, device: str = "cpu"
) -> np.ndarray:
    """Actions ``(N, 2)`` for a batch of env observations: sampled from the tanh-Gaussian
    (``stochastic``) or the deterministic ``tanh(mean)``."""
    inputs = encode(bundle, env_batch(obs, device))
    actor = bundle.policy.actor
    action = actor.sample(inputs)[0] if stochastic else actor.deterministic(inputs)
    return bundle.postprocessor(action).cpu().numpy().astype(np.float32)
