"""Fine-tuning with a frozen encoder (``uav-finetune --policy.freeze_encoder=true``): the
replay buffer stores the start policy's encoder features instead of observations, and each SAC
update trains the MLP heads alone (actor, Q heads, temperature) on them.

The encoder runs once per env step, on the observations the policy acts on, and never in an
update; a stored O4 transition shrinks from ~4.5 kB to 4 bytes per feature (192 by default).
The encoder must be a trained one (a ``uav_bc`` or ``uav_sac`` checkpoint) and the critics must
read it (``shared_encoder``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from uav_lerobot.rl.policy import PolicyBundle, encode, env_batch

FEATURES = "features"


def feature_space(bundle: PolicyBundle) -> spaces.Dict:
    """The buffer's observation space: the encoder's output vector."""
    width = bundle.policy.actor.encoder.output_dim
    return spaces.Dict({FEATURES: spaces.Box(-np.inf, np.inf, (width,), np.float32)})


@torch.no_grad()
def encode_features(
    bundle: PolicyBundle, obs: Mapping[str, np.ndarray], device: str = "cpu"
) -> dict[str, np.ndarray]:
    """``{"features": (N, D) float32}`` of a batch of env observations."""
    features = bundle.policy.actor.encoder(encode(bundle, env_batch(obs, device)))
    return {FEATURES: features.cpu().numpy()}


def encode_finals(
    bundle: PolicyBundle, finals: Mapping[int, Mapping[str, np.ndarray]], device: str = "cpu"
) -> dict[int, dict[str, np.ndarray]]:
    """The features of each ended env's final observation, by env index."""
    if not finals:
        return {}
    envs = list(finals)
    batch = {k: np.stack([finals[e][k] for e in envs]) for k in finals[envs[0]]}
    features = encode_features(bundle, batch, device)[FEATURES]
    return {e: {FEATURES: features[i]} for i, e in enumerate(envs)}


@torch.no_grad()
def act_on_features(
    bundle: PolicyBundle, features: np.ndarray, stochastic: bool, device: str = "cpu"
) -> np.ndarray:
    """Actions ``(N, 2)`` from encoder features, as :func:`uav_lerobot.rl.policy.act` gives
    from the observations they encode."""
    actor = bundle.policy.actor
    h = torch.from_numpy(features).to(device)
    action, _, deterministic = actor.sample_and_mean_from_features(h)
    chosen = action if stochastic else deterministic
    return bundle.postprocessor(chosen).cpu().numpy().astype(np.float32)


def feature_batch(batch: Mapping[str, Any]) -> dict[str, Any]:
    """A buffer batch of stored features as an update's batch: ``observation`` and
    ``next_observation`` become the feature tensors themselves."""
    key = "observation." + FEATURES
    return {
        **batch,
        "observation": batch["observation"][key],
        "next_observation": batch["next_observation"][key],
    }
