"""The ``uav_bc`` policy: the thesis's actor trained by behaviour cloning (eq. 5.1, L1 loss), or
the same network with a categorical head over an action grid (``head=bins``)."""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor

from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.loading import StrictLoadingMixin
from lerobot_policy_uav.networks import UAVActor, UAVBinnedActor

ACTION_PAD_KEY = f"{ACTION}_is_pad"


def masked_mean(values: Tensor, is_pad: Tensor | None = None) -> Tensor:
    """Mean over the batch (dim 0) of ``values`` ``(B, ...)`` without the padded samples.
    ``is_pad`` is ``(B,)`` or ``(B, 1)`` booleans (LeRobot's ``action_is_pad``); an all-padded
    batch gives 0."""
    if is_pad is None:
        return values.mean(dim=0)
    keep = (~is_pad.reshape(-1).bool()).to(values.dtype).reshape(-1, *[1] * (values.dim() - 1))
    return (values * keep).sum(dim=0) / keep.sum().clamp(min=1.0)


def masked_regression_loss(
    predicted: Tensor, target: Tensor, is_pad: Tensor | None = None, kind: str = "l1"
) -> tuple[Tensor, Tensor]:
    """Mean L1 (or, with ``kind="l2"``, squared error) over the action components of the
    non-padded samples (:func:`masked_mean`): ``(loss, per-component loss (action_dim,))``."""
    if kind not in ("l1", "l2"):
        raise ValueError(f"loss kind must be 'l1' or 'l2', got {kind!r}")
    error = (predicted - target).abs() if kind == "l1" else (predicted - target).pow(2)
    per_component = masked_mean(error, is_pad)
    return per_component.mean(), per_component


class UAVBCPolicy(StrictLoadingMixin, PreTrainedPolicy):
    """:class:`~lerobot_policy_uav.networks.UAVActor` trained to imitate the expert's action.

    Inputs: the canonical tensors from ``make_uav_bc_pre_post_processors``'s preprocessor.
    ``select_action`` returns ``tanh(mean)`` in the action box (or a sample if
    ``config.sample_actions``)."""

    config_class = UAVBCConfig
    name = "uav_bc"

    def __init__(self, config: UAVBCConfig, **kwargs: Any) -> None:
        super().__init__(config)
        config.validate_features()
        self.config: UAVBCConfig = config
        self.actor: UAVActor | UAVBinnedActor
        if config.head == "bins":
            self.actor = UAVBinnedActor(
                config.network_spec(),
                action_low=config.action_low,
                action_high=config.action_high,
                forward_bins=config.forward_bins,
                yaw_bins=config.yaw_bins,
            )
        else:
            self.actor = UAVActor(
                config.network_spec(),
                action_low=config.action_low,
                action_high=config.action_high,
                log_std_min=config.log_std_min,
                log_std_max=config.log_std_max,
            )

    def get_optim_params(self) -> Any:
        """All parameters, one group."""
        return self.parameters()

    def reset(self) -> None:
        """Nothing to clear: the policy keeps no history and no action queue."""

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """BC loss: L1 (``config.loss``) between the deterministic action and
        ``batch["action"]`` (B, 2), masked by ``action_is_pad`` when present. Logs the
        per-component loss (forward, yaw) as ``l1_forward`` / ``l1_yaw`` (``l2_...``).
        With ``head=bins``: the cross-entropy of the expert action's class (logged as ``ce``,
        with the mode's ``accuracy`` and its ``l1_forward`` / ``l1_yaw``)."""
        if isinstance(self.actor, UAVBinnedActor):
            return self._binned_loss(batch)
        predicted = self.actor.deterministic(batch)
        loss, per_component = masked_regression_loss(
            predicted, batch[ACTION], batch.get(ACTION_PAD_KEY), self.config.loss
        )
        detached = per_component.detach()
        kind = self.config.loss
        info = {f"{kind}_forward": detached[0].item(), f"{kind}_yaw": detached[1].item()}
        return loss, info

    def _binned_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        actor = self.actor
        logits = actor(batch)
        target = actor.classes(batch[ACTION])
        is_pad = batch.get(ACTION_PAD_KEY)
        loss = masked_mean(F.cross_entropy(logits, target, reduction="none"), is_pad)
        with torch.no_grad():
            mode = logits.argmax(dim=-1)
            accuracy = masked_mean((mode == target).to(loss.dtype), is_pad)
            _, l1 = masked_regression_loss(actor.centres[mode], batch[ACTION], is_pad)
        info = {
            "ce": loss.item(),
            "accuracy": accuracy.item(),
            "l1_forward": l1[0].item(),
            "l1_yaw": l1[1].item(),
        }
        return loss, info

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """A one-step chunk ``(B, 1, action_dim)``."""
        return self.select_action(batch).unsqueeze(1)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """``(B, action_dim)``: ``tanh(mean)`` rescaled to the box (``head=bins``: the most
        likely class's centre), or a sample when ``config.sample_actions``."""
        if self.config.sample_actions:
            action, _ = self.actor.sample(batch)
            return action
        return self.actor.deterministic(batch)
