"""Soft Actor-Critic for the ``uav_sac`` policy (thesis section 5.3; CleanRL's
``sac_continuous_action.py`` is the model), on canonical observation batches.

One update, top to bottom:

1. critic: ``y = r + gamma (1 - terminated) (min_i Q'_i(s', a') - alpha log pi(a'|s'))`` with
   ``a' ~ pi(s')`` and the Polyak target critics ``Q'``; loss ``sum_i mean (Q_i(s, a) - y)^2``;
2. actor: ``mean(alpha log pi(a~|s) - min_i Q_i(s, a~))`` with ``a~ ~ pi(s)`` reparameterised;
3. temperature: ``-mean(log_alpha (log pi(a~|s) + target_entropy))`` (auto-tuned entropy);
4. targets: ``theta' <- (1 - tau) theta' + tau theta``.

With demonstrations in the batch (its last ``demo_rows`` rows) and ``bc_weight`` > 0, the actor's
loss also has a behaviour-cloning term, ``bc_weight * mean ||mu(s_demo) - a_demo||^2`` on the
deterministic action ``mu`` (as in Nair et al. 2018, "Overcoming exploration in RL with
demonstrations"): it holds a pretrained actor near the expert while the critic is still young.

Encoding is what an update costs, so each observation is encoded once. The actor's loss reuses
the critic's features of ``s`` (detached, taken before the critic's step). With the policy's
``shared_encoder`` (DrQ-v2's layout, the default) there is one encoder, the actor's, trained by
the critic loss: ``s`` is encoded once with backward, and ``s'`` once, for both the actor's next
action and the target Q heads. Otherwise (``shared_encoder=false``, the thesis's layout) actor,
critics and target critics each encode with their own encoder: four passes, two with backward.
Every loss is checked before its optimiser steps: a NaN or inf raises
:class:`NonFiniteLossError` and leaves the weights as they were.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor


class NonFiniteLossError(FloatingPointError):
    """A SAC loss became NaN or inf; the weights were left as they were before that step."""

    def __init__(self, name: str, value: float) -> None:
        super().__init__(f"SAC {name} loss is {value}: stopped before applying it")
        self.name, self.value = name, value


@dataclass(frozen=True)
class SACLosses:
    """The three losses of one batch and what they were computed from."""

    critic: Tensor
    actor: Tensor
    temperature: Tensor
    q_mean: float
    log_prob_mean: float
    alpha: float

    def scalars(self) -> dict[str, float]:
        """Loggable floats."""
        return {
            "critic_loss": self.critic.item(),
            "actor_loss": self.actor.item(),
            "temperature_loss": self.temperature.item(),
            "q_mean": self.q_mean,
            "entropy": -self.log_prob_mean,
            "alpha": self.alpha,
        }


@torch.no_grad()
def soft_next_value(policy: Any, next_obs: Mapping[str, Tensor]) -> Tensor:
    """``min_i Q'_i(s', a') - alpha log pi(a'|s')`` with ``a' ~ pi(s')``, ``(B,)``."""
    if policy.config.shared_encoder:
        next_features = policy.critic_features(next_obs)
        next_action, next_log_prob, _ = policy.actor.sample_and_mean_from_features(next_features)
        next_q = policy.critic_target.q_values(next_features, next_action)
    else:
        next_action, next_log_prob = policy.actor.sample(next_obs)
        next_q = policy.critic_target(next_obs, next_action)
    return next_q.min(dim=0).values - policy.temperature * next_log_prob


def critic_loss(
    policy: Any,
    obs: Mapping[str, Tensor],
    action: Tensor,
    reward: Tensor,
    next_obs: Mapping[str, Tensor],
    terminated: Tensor,
    gamma: float | Tensor,
    train_encoder: bool = True,
) -> tuple[Tensor, Tensor, Tensor]:
    """``(loss, critic features of obs, Q(s, a) (num_critics, B))`` of the soft Bellman error.
    ``gamma`` may be a ``(B,)`` tensor (n-step transitions: ``gamma^m`` each).
    ``train_encoder=False`` encodes ``obs`` without gradient (the Q heads alone learn)."""
    target = reward + gamma * (1.0 - terminated) * soft_next_value(policy, next_obs)
    with torch.set_grad_enabled(train_encoder and torch.is_grad_enabled()):
        features = policy.critic_features(obs)
    q = policy.critic.q_values(features, action)
    loss = F.mse_loss(q, target.expand_as(q), reduction="none").mean(dim=1).sum()
    return loss, features, q


@contextmanager
def _frozen(module: torch.nn.Module) -> Iterator[None]:
    """``module``'s parameters need no gradient inside the block (saves their backward)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


def actor_losses(
    policy: Any, obs: Mapping[str, Tensor], critic_features: Tensor, target_entropy: float
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """``(actor loss, temperature loss, log pi (B,), deterministic actions (B, 2))`` for
    reparameterised samples of ``obs``; the deterministic actions come from the same pass. With
    a shared encoder the actor reads ``critic_features`` (detached) instead of encoding ``obs``."""
    features = critic_features.detach()
    if policy.config.shared_encoder:
        action, log_prob, deterministic = policy.actor.sample_and_mean_from_features(features)
    else:
        action, log_prob, deterministic = policy.actor.sample_and_mean(obs)
    with _frozen(policy.critic):  # the actor's gradient flows through Q, not into it
        q = policy.critic.q_values(features, action).min(dim=0).values
    actor = (policy.temperature.detach() * log_prob - q).mean()
    temperature = -(policy.log_alpha * (log_prob.detach() + target_entropy)).mean()
    return actor, temperature, log_prob, deterministic


def bc_loss(deterministic: Tensor, action: Tensor, demo_rows: int) -> Tensor | None:
    """Mean squared error of the deterministic actions against the demo actions on the batch's
    last ``demo_rows`` rows; ``None`` without demo rows."""
    if demo_rows <= 0:
        return None
    return F.mse_loss(deterministic[-demo_rows:], action[-demo_rows:])


def batch_critic_loss(
    policy: Any, batch: Mapping[str, Any], gamma: float, train_encoder: bool = True
) -> tuple[Tensor, Tensor, Tensor]:
    """:func:`critic_loss` of a batch (``observation``, ``next_observation``: canonical inputs;
    ``action``, ``reward``, ``terminated``; an n-step batch's ``discount`` replaces
    ``gamma``)."""
    return critic_loss(
        policy,
        batch["observation"],
        batch["action"],
        batch["reward"],
        batch["next_observation"],
        batch["terminated"],
        batch.get("discount", gamma),
        train_encoder,
    )


def sac_losses(
    policy: Any, batch: Mapping[str, Any], gamma: float = 0.99, target_entropy: float = -2.0
) -> SACLosses:
    """All three losses of ``batch`` (as :func:`batch_critic_loss` reads it), without stepping
    anything."""
    critic, features, q = batch_critic_loss(policy, batch, gamma)
    actor, temperature, log_prob, _ = actor_losses(
        policy, batch["observation"], features, target_entropy
    )
    return SACLosses(
        critic,
        actor,
        temperature,
        q.mean().item(),
        log_prob.mean().item(),
        policy.temperature.item(),
    )


def _check(name: str, loss: Tensor) -> None:
    value = loss.item()
    if not math.isfinite(value):
        raise NonFiniteLossError(name, value)


@dataclass
class SACHyperparameters:
    """What one SAC update needs besides the networks."""

    actor_lr: float = 1e-5
    critic_lr: float = 1e-5
    temperature_lr: float = 1e-5
    gamma: float = 0.99
    tau: float = 0.005
    target_entropy: float = -2.0
    grad_clip_norm: float = 0.0  # 0: no clipping
    reward_scale: float = 1.0  # rewards are multiplied by it in the critic's target
    bc_weight: float = 0.0  # weight of the BC term on the batch's demo rows (0: none)


class SACUpdater:
    """Adam optimisers for actor, critics and temperature, and the update of one batch.

    ``freeze_encoder`` leaves the actor's (shared) encoder out of every optimiser: the batches
    then hold its features (:mod:`uav_lerobot.rl.frozen`) and the heads alone learn."""

    def __init__(self, policy: Any, hp: SACHyperparameters, freeze_encoder: bool = False) -> None:
        self.policy, self.hp = policy, hp
        groups = policy.get_optim_params()
        if freeze_encoder:
            if not policy.config.shared_encoder:
                raise ValueError("a frozen encoder needs a policy whose critics share it")
            policy.actor.encoder.requires_grad_(False)
            frozen = {id(p) for p in policy.actor.encoder.parameters()}
            groups = {k: [p for p in v if id(p) not in frozen] for k, v in groups.items()}
        self._actor_params, self._critic_params = groups["actor"], groups["critic"]
        self.actor_optimizer = torch.optim.Adam(self._actor_params, lr=hp.actor_lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self._critic_params, lr=hp.critic_lr, fused=True)
        self.temperature_optimizer = torch.optim.Adam(groups["temperature"], lr=hp.temperature_lr)
        self._online = list(policy.critic.parameters())
        self._target = list(policy.critic_target.parameters())

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """The optimisers by name (for checkpoints)."""
        return {
            "actor": self.actor_optimizer,
            "critic": self.critic_optimizer,
            "temperature": self.temperature_optimizer,
        }

    def _step(self, optimizer: torch.optim.Optimizer, loss: Tensor, params: Any) -> None:
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.hp.grad_clip_norm > 0:
            torch.nn.utils.clip_grad_norm_(params, self.hp.grad_clip_norm)
        optimizer.step()

    def update(self, batch: Mapping[str, Any], update_actor: bool = True) -> dict[str, float]:
        """One SAC update on a canonical batch (see the module docstring); returns its scalars.
        ``update_actor=False`` steps the critics (and their targets) only: a critic warm-up
        that keeps a pretrained actor from chasing a still-random critic; a shared encoder, the
        actor's, stays frozen then too (only the Q heads learn).

        Raises :class:`NonFiniteLossError` before applying a NaN/inf loss."""
        policy, hp = self.policy, self.hp
        train_encoder = update_actor or not policy.config.shared_encoder
        if hp.reward_scale != 1.0:
            batch = {**batch, "reward": batch["reward"] * hp.reward_scale}
        critic, features, q = batch_critic_loss(policy, batch, hp.gamma, train_encoder)
        _check("critic", critic)
        self._step(self.critic_optimizer, critic, self._critic_params)

        actor, temperature, log_prob, deterministic = actor_losses(
            policy, batch["observation"], features, hp.target_entropy
        )
        bc = bc_loss(deterministic, batch["action"], int(batch.get("demo_rows", 0)))
        if bc is not None and hp.bc_weight > 0:
            actor = actor + hp.bc_weight * bc
        _check("actor", actor)
        _check("temperature", temperature)
        if update_actor:
            self._step(self.actor_optimizer, actor, self._actor_params)
            self._step(self.temperature_optimizer, temperature, [policy.log_alpha])

        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online, hp.tau)
        return {
            "critic_loss": critic.item(),
            "actor_loss": actor.item(),
            "temperature_loss": temperature.item(),
            "q_mean": q.mean().item(),
            "entropy": -log_prob.mean().item(),
            "alpha": policy.temperature.item(),
            **({"bc_loss": bc.item()} if bc is not None else {}),
        }
