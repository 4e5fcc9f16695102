"""The ``uav_evaltest`` test policy: action = (sigmoid, tanh) of linear maps of the depth line."""

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from .configuration_uav_evaltest import UavEvaltestConfig

DEPTH_LINE = "observation.depth_line"


class UavEvaltestPolicy(PreTrainedPolicy):
    """Linear depth-line policy; counts its resets so tests can check them."""

    config_class = UavEvaltestConfig
    name = "uav_evaltest"

    def __init__(self, config: UavEvaltestConfig, **kwargs) -> None:
        super().__init__(config)
        self.linear = nn.Linear(64, 2)
        self.resets = 0

    def get_optim_params(self) -> dict:
        """All parameters."""
        return self.parameters()

    def reset(self) -> None:
        """Count episode starts."""
        self.resets += 1

    def _action(self, batch: dict[str, Tensor]) -> Tensor:
        z = self.linear(batch[DEPTH_LINE])
        return torch.stack([torch.sigmoid(z[:, 0]), torch.tanh(z[:, 1])], dim=1)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """L1 to the batch's action."""
        loss = (self._action(batch) - batch["action"]).abs().mean()
        return loss, {}

    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """A chunk of one action."""
        return self._action(batch)[:, None]

    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """``(batch, 2)`` actions."""
        return self._action(batch)
