"""``uav_sac``: the thesis's SAC-fine-tuned actor and its twin critics (``uav-finetune``).

The network fields are exactly ``uav_bc``'s (the class extends :class:`UAVBCConfig`), so a BC
checkpoint's actor loads into a ``uav_sac`` policy unchanged, and the same pre/post-processors
apply. The critics add ``num_critics`` and ``critic_layer_norm``; the SAC training
hyperparameters (learning rates, entropy coefficient, discount, ...) belong to the training run
(``uav-finetune``'s config, saved next to the checkpoint as ``train_config.json``).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig


@PreTrainedConfig.register_subclass("uav_sac")
@dataclass
class UAVSACConfig(UAVBCConfig):
    """Configuration of the ``uav_sac`` policy: ``uav_bc``'s actor fields plus the critics'."""

    # Q functions over the critic's shared encoder (the thesis's twin critics: 2).
    num_critics: int = 2
    # LayerNorm after each hidden layer of the Q heads (RLPD's recipe when mixing demos).
    critic_layer_norm: bool = False
    # The critics read the actor's encoder (trained by the critic loss; the actor's loss sees
    # its features detached, as in DrQ-v2), so an update encodes s with backward once and s'
    # once; false: the critics have an encoder of their own, with a Polyak target copy.
    shared_encoder: bool = True
    # Entropy coefficient the temperature parameter starts from (log stored in the weights).
    temperature_init: float = 0.01

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.head != "gaussian":
            raise ValueError(
                f"uav_sac fine-tunes the tanh-Gaussian actor; a --policy.head={self.head} "
                "checkpoint cannot start SAC (train the BC stage with --policy.head=gaussian)"
            )
        if self.num_critics < 1:
            raise ValueError(f"--policy.num_critics must be >= 1, got {self.num_critics}")
        if self.temperature_init <= 0:
            raise ValueError(f"--policy.temperature_init must be > 0, got {self.temperature_init}")
