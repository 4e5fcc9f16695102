"""Config of the ``uav_evaltest`` test policy: a linear map from the depth line to the action."""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig


@PreTrainedConfig.register_subclass("uav_evaltest")
@dataclass
class UavEvaltestConfig(PreTrainedConfig):
    """Test policy config; ``observations`` names the env observation set, like ``uav_bc``."""

    observations: str = "O4"
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    @property
    def observation_delta_indices(self) -> None:
        """No temporal stacking."""
        return None

    @property
    def action_delta_indices(self) -> None:
        """One action per step."""
        return None

    @property
    def reward_delta_indices(self) -> None:
        """No reward input."""
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        """Plain Adam."""
        return AdamConfig(lr=1e-3)

    def get_scheduler_preset(self) -> None:
        """No scheduler."""
        return None

    def validate_features(self) -> None:
        """Anything goes."""
