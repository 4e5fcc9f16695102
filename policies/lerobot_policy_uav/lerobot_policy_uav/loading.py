"""Loading ``uav_bc`` / ``uav_sac`` checkpoints whose network fields predate today's defaults.

LeRobot parses a checkpoint's ``config.json`` into today's config class, so a field the file
does not have takes today's default. For the fields that fix the network's shape that would be
wrong: a checkpoint saved before ``encoder`` existed holds a ConvNeXt (``convnext_gap``), one
saved before ``flat_features`` existed concatenates its 1-D inputs unprojected, one saved before
``shared_encoder`` existed has critics with their own encoder, and one saved before
``map_pool`` existed reads its occupancy map cell by cell. So a field
missing from the file takes the value every checkpoint had before the field was added
(:data:`FIELDS_BEFORE_DEFAULTS`), and the weights then load strictly: a state dict that does
not fit the network is refused with one line naming the encoder, never loaded in part.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.device_utils import resolve_safetensors_device
from safetensors import safe_open
from safetensors.torch import load_model

#: What a checkpoint whose config.json lacks the field was trained with.
FIELDS_BEFORE_DEFAULTS: dict[str, Any] = {
    "encoder": "convnext_gap",
    "flat_features": 0,
    "shared_encoder": False,
    "map_pool": 1,
}


class CheckpointMismatchError(ValueError):
    """A checkpoint's weights do not fit the network its config describes."""


def restore_missing_network_fields(config: PreTrainedConfig, checkpoint: str | Path) -> None:
    """Set each :data:`FIELDS_BEFORE_DEFAULTS` field that ``config`` has but the checkpoint's
    ``config.json`` (a local folder) does not to its value from before the field existed."""
    config_file = Path(checkpoint) / "config.json"
    if not config_file.is_file():
        return
    saved = json.loads(config_file.read_text())
    for name, value in FIELDS_BEFORE_DEFAULTS.items():
        if hasattr(config, name) and name not in saved:
            setattr(config, name, value)


def describe_network(config: PreTrainedConfig) -> str:
    """``"encoder 'cnn', shared_encoder=True"``: the fields that fix the network's layout."""
    parts = [
        f"encoder {getattr(config, 'encoder', '?')!r}",
        f"flat_features={getattr(config, 'flat_features', '?')}",
    ]
    if getattr(config, "clearance_sectors", 0):
        parts.append(f"clearance_sectors={config.clearance_sectors}")
    if hasattr(config, "shared_encoder"):
        parts.append(f"shared_encoder={config.shared_encoder}")
    return ", ".join(parts)


def load_weights_strictly(model: PreTrainedPolicy, model_file: str, device: str) -> None:
    """Load ``model.safetensors`` into ``model``, refusing (one line) a state dict with missing
    or unexpected keys or other shapes instead of loading what fits."""
    expected = model.state_dict()
    with safe_open(model_file, framework="pt", device="cpu") as f:
        saved = {key: f.get_slice(key).get_shape() for key in f.keys()}  # noqa: SIM118
    missing = sorted(set(expected) - set(saved))
    unexpected = sorted(set(saved) - set(expected))
    reshaped = sorted(
        k for k in set(expected) & set(saved) if list(expected[k].shape) != list(saved[k])
    )
    if missing or unexpected or reshaped:
        problems = [
            f"{label} {len(keys)} (e.g. {keys[0]})"
            for label, keys in (
                ("missing", missing),
                ("unexpected", unexpected),
                ("other shape", reshaped),
            )
            if keys
        ]
        raise CheckpointMismatchError(
            f"{model_file}: its weights do not fit a {model.name} network with "
            f"{describe_network(model.config)} ({'; '.join(problems)} tensors); set the "
            "encoder it was trained with in its config.json"
        )
    load_model(model, model_file, strict=True, device=resolve_safetensors_device(device))


class StrictLoadingMixin:
    """``from_pretrained`` for the ``uav_*`` policies: the missing-field defaults of
    :func:`restore_missing_network_fields`, then :func:`load_weights_strictly`."""

    @classmethod
    def from_pretrained(  # type: ignore[override]
        cls, pretrained_name_or_path: str | Path, *, config: PreTrainedConfig | None = None, **kw
    ) -> Any:
        """LeRobot's ``from_pretrained`` with the checkpoint's own network fields restored."""
        if config is None:
            hub = (
                "force_download",
                "proxies",
                "token",
                "cache_dir",
                "local_files_only",
                "revision",
            )
            config = PreTrainedConfig.from_pretrained(
                pretrained_name_or_path, **{k: kw[k] for k in hub if k in kw}
            )
        restore_missing_network_fields(config, pretrained_name_or_path)
        return super().from_pretrained(pretrained_name_or_path, config=config, **kw)  # type: ignore[misc]

    @classmethod
    def _load_as_safetensor(cls, model: Any, model_file: str, map_location: str, strict: bool):
        """Strict in any case: a partial load would fly a half-random network."""
        load_weights_strictly(model, model_file, map_location)
        return model
