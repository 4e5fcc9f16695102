"""The ``uav_sac`` policy: the ``uav_bc`` actor, twin critics, their target copy and the
entropy temperature, all in one LeRobot ``PreTrainedPolicy`` (so ``model.safetensors`` holds
everything a fine-tuning run needs, and ``lerobot-eval`` / ``uav-eval`` act with the actor alone).

The SAC update itself lives in :mod:`uav_lerobot.rl.sac`; :meth:`UAVSACPolicy.forward` computes
its losses on a transition batch.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from lerobot_policy_uav.configuration_uav_sac import UAVSACConfig
from lerobot_policy_uav.loading import StrictLoadingMixin
from lerobot_policy_uav.networks import UAVActor, UAVCritic


class UAVSACPolicy(StrictLoadingMixin, PreTrainedPolicy):
    """Actor (:class:`UAVActor`, exactly ``uav_bc``'s), critics (:class:`UAVCritic`), a Polyak
    target copy of the critics and ``log_alpha``.

    With ``config.shared_encoder`` (the default) the critics are Q heads over the actor's
    encoder, and their target copy is of the heads alone (the next state is encoded by the
    online encoder, as in DrQ-v2); otherwise each critic set has its own encoder.

    ``select_action`` is ``tanh(mean)`` in the action box (deterministic, as ``uav_bc``), or a
    sample when ``config.sample_actions``."""

    config_class = UAVSACConfig
    name = "uav_sac"

    def __init__(self, config: UAVSACConfig, **kwargs: Any) -> None:
        super().__init__(config)
        config.validate_features()
        self.config: UAVSACConfig = config
        spec = config.network_spec()
        action_dim = len(config.action_low)
        self.actor = UAVActor(
            spec,
            action_low=config.action_low,
            action_high=config.action_high,
            log_std_min=config.log_std_min,
            log_std_max=config.log_std_max,
        )
        own = not config.shared_encoder
        self.critic = UAVCritic(
            spec, action_dim, config.num_critics, config.critic_layer_norm, own_encoder=own
        )
        self.critic_target = UAVCritic(
            spec, action_dim, config.num_critics, config.critic_layer_norm, own_encoder=own
        )
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(config.temperature_init)))

    @property
    def temperature(self) -> Tensor:
        """The entropy coefficient ``alpha = exp(log_alpha)``."""
        return self.log_alpha.exp()

    def critic_features(self, inputs: dict[str, Tensor] | Tensor) -> Tensor:
        """The features the critics read: the actor's encoder's (shared) or their own. A tensor
        is taken as the shared encoder's features already (a frozen encoder's, stored in the
        replay buffer)."""
        if isinstance(inputs, Tensor):
            if not self.config.shared_encoder:
                raise ValueError("stored features need shared_encoder=true")
            return inputs
        if self.config.shared_encoder:
            return self.actor.encoder(inputs)
        return self.critic.encode(inputs)

    def get_optim_params(self) -> dict[str, Any]:
        """Parameter groups of SAC's three optimisers: ``actor``, ``critic``, ``temperature``.
        A shared encoder belongs to the critic's group: the critic loss trains it."""
        if not self.config.shared_encoder:
            return {
                "actor": list(self.actor.parameters()),
                "critic": list(self.critic.parameters()),
                "temperature": [self.log_alpha],
            }
        encoder = list(self.actor.encoder.parameters())
        encoder_ids = {id(p) for p in encoder}
        return {
            "actor": [p for p in self.actor.parameters() if id(p) not in encoder_ids],
            "critic": encoder + list(self.critic.parameters()),
            "temperature": [self.log_alpha],
        }

    def reset(self) -> None:
        """Nothing to clear: the policy keeps no history and no action queue."""

    def forward(self, batch: dict[str, Any]) -> tuple[Tensor, dict[str, float]]:
        """SAC's losses on a transition batch (:func:`uav_lerobot.rl.sac.sac_losses`): returns
        ``critic + actor + temperature`` loss and each part. The batch holds ``observation`` and
        ``next_observation`` (canonical inputs by dataset key), ``action`` (B, 2), ``reward``
        (B,) and ``terminated`` (B,); ``gamma`` and ``target_entropy`` may override the
        defaults (0.99, -action_dim)."""
        from uav_lerobot.rl.sac import sac_losses

        losses = sac_losses(
            self,
            batch,
            gamma=float(batch.get("gamma", 0.99)),
            target_entropy=float(batch.get("target_entropy", -len(self.config.action_low))),
        )
        total = losses.critic + losses.actor + losses.temperature
        return total, losses.scalars()

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """A one-step chunk ``(B, 1, action_dim)``."""
        return self.select_action(batch).unsqueeze(1)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """``(B, action_dim)``: the actor's deterministic action, or a sample when
        ``config.sample_actions``."""
        if self.config.sample_actions:
            action, _ = self.actor.sample(batch)
            return action
        return self.actor.deterministic(batch)
