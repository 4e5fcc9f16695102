"""Loading a LeRobot checkpoint (``pretrained_model/``, type ``uav_bc``/``uav_sac``) as a pilot.

The loader follows LeRobot's documented API: ``PreTrainedConfig.from_pretrained`` resolves the
config class from ``config.json``'s ``type`` (plugins are imported first with
``register_third_party_plugins``), ``get_policy_class(type).from_pretrained`` loads the weights,
and ``make_pre_post_processors(config, pretrained_path=...)`` reloads the saved processor
pipelines. At each step the env observation dict becomes ``observation.<key>`` float32 tensors
with a batch dimension, shaped like the config's input features; the preprocessor, the policy's
``select_action`` and the postprocessor then give the ``(forward, yaw_rate)`` action.

torch and LeRobot are imported lazily: the built-in baselines never pay for them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uav_lerobot.data.features import CLASS_IMAGE_PALETTES, OBSERVATION_FEATURES
from uav_lerobot.envs.observations import ALL_KEYS, resolve_observation_keys
from uav_lerobot.experts.base import ScriptedPilot

if TYPE_CHECKING:
    import torch

    from uav_lerobot.envs.explore_env import ExploreEnv

#: Policy types ``uav-eval`` can drive (their observations are this project's env keys).
SUPPORTED_POLICY_TYPES: tuple[str, ...] = ("uav_bc", "uav_sac")
#: The weights file of a LeRobot ``pretrained_model/`` folder.
WEIGHTS_FILE = "model.safetensors"
#: The run configuration ``uav-finetune`` (and ``lerobot-train``) saves beside the weights.
TRAIN_CONFIG_FILE = "train_config.json"
OBS_PREFIX = "observation."
_PREPROCESSOR_FILE = "policy_preprocessor.json"
_PLUGIN_HINT = (
    "is the lerobot_policy_uav plugin installed? (pip install -e policies/lerobot_policy_uav)"
)


class CheckpointError(ValueError):
    """A checkpoint cannot be evaluated; ``str(err)`` says why (one line, for the user)."""


def read_checkpoint_config(path: str | Path) -> dict[str, Any]:
    """``config.json`` of the checkpoint folder ``path``, checked for a supported ``type``.

    Raises ``FileNotFoundError`` (no folder / no config.json) or :class:`CheckpointError`
    (bad JSON, missing or unsupported type), each naming the file.
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(
            f"policy checkpoint {path} is not a directory (expected a LeRobot pretrained_model/)"
        )
    config_file = path / "config.json"
    if not config_file.is_file():
        raise FileNotFoundError(
            f"{config_file} not found: --policy.path must be a LeRobot pretrained_model/ folder"
        )
    try:
        config = json.loads(config_file.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{config_file} is not valid JSON: {e}") from e
    policy_type = config.get("type") if isinstance(config, dict) else None
    if policy_type is None:
        raise CheckpointError(f"{config_file} has no 'type' field: not a LeRobot policy config")
    if policy_type not in SUPPORTED_POLICY_TYPES:
        raise CheckpointError(
            f"{config_file}: policy type {policy_type!r} is not supported by uav-eval "
            f"(supported: {', '.join(SUPPORTED_POLICY_TYPES)})"
        )
    return config


def verify_weights(path: str | Path) -> None:
    """Raise :class:`CheckpointError` when the checkpoint folder's ``model.safetensors`` is
    there but cannot be read (truncated, or not a safetensors file); a missing one is left to
    the loader, which names it."""
    weights = Path(path) / WEIGHTS_FILE
    if not weights.is_file():
        return
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(weights), framework="numpy"):
            pass
    except (SafetensorError, OSError) as e:
        raise CheckpointError(f"{weights} is truncated or corrupt ({e})") from None


def checkpoint_observations(config: Mapping[str, Any]) -> tuple[str, ...]:
    """The env observation keys a checkpoint needs: its config's ``observations`` set (``O4``,
    a key list...) or else the ``observation.<key>`` names of its ``input_features``."""
    if config.get("observations"):
        return resolve_observation_keys(config["observations"])
    names = [k for k in config.get("input_features") or {} if k.startswith(OBS_PREFIX)]
    keys = tuple(k.removeprefix(OBS_PREFIX) for k in names)
    unknown = [k for k in keys if k not in ALL_KEYS]
    if unknown or not keys:
        raise CheckpointError(
            f"cannot tell the checkpoint's observations: input features {names} "
            f"(env keys: {', '.join(ALL_KEYS)}) and no 'observations' field"
        )
    return resolve_observation_keys(keys)


def default_label(path: str | Path) -> str:
    """The name a checkpoint is shown under: ``bc`` for a ``uav_bc``; for a ``uav_sac``, what
    the ``train_config.json`` that ``uav-finetune`` writes beside it records: ``sac`` from
    scratch, ``bc_sac`` fine-tuned from a ``uav_bc`` (or from a checkpoint it cannot read any
    more), and a ``uav_sac`` started from another one takes that one's name. Without that file
    (a checkpoint written by other tools), the type without its ``uav_`` prefix."""
    path = Path(path)
    for _ in range(8):  # a chain of fine-tunes, each from the one before
        policy_type = read_checkpoint_config(path)["type"]
        train_config = path / TRAIN_CONFIG_FILE
        if policy_type != "uav_sac" or not train_config.is_file():
            return policy_type.removeprefix("uav_")
        try:
            run = json.loads(train_config.read_text())
        except json.JSONDecodeError as e:
            raise CheckpointError(f"{train_config} is not valid JSON: {e}") from e
        start = (run.get("policy") or {}).get("path")
        if run.get("from_scratch") or not start:
            return "sac"
        start = Path(start)
        try:
            if read_checkpoint_config(start)["type"] != "uav_sac":
                return "bc_sac"
        except (OSError, ValueError):
            return "bc_sac"
        path = start
    return "bc_sac"


def checkpoint_summary(path: str | Path) -> tuple[str, tuple[str, ...]]:
    """``(policy type, env observation keys)`` of a checkpoint, without importing LeRobot."""
    config = read_checkpoint_config(path)
    return config["type"], checkpoint_observations(config)


def observation_batch(
    obs: Mapping[str, np.ndarray], input_shapes: Mapping[str, tuple[int, ...]], device: str = "cpu"
) -> dict[str, torch.Tensor]:
    """Env observations as policy inputs: ``observation.<key>`` float32 tensors of shape
    ``(1, *input_shapes[name])`` (the env array reshaped when only the layout differs, e.g.
    a 48x64 depth image for a 1x48x64 feature). Dataset keys are mapped back to env keys
    (``observation.images.semantic`` -> ``semantic``); class maps stored as palette images in
    datasets are passed as the env's class ids with a batch dimension, which the ``uav_*``
    processors one-hot exactly like the palette form. Raises :class:`CheckpointError` on a
    missing key or an incompatible size."""
    import torch

    env_keys = {dataset_key: env_key for env_key, dataset_key in OBSERVATION_FEATURES.items()}
    batch = {}
    for name, shape in input_shapes.items():
        key = env_keys.get(name, name.removeprefix(OBS_PREFIX))
        if name in CLASS_IMAGE_PALETTES and key in obs:
            ids = torch.from_numpy(np.asarray(obs[key], dtype=np.float32))
            batch[name] = ids.unsqueeze(0).to(device)
            continue
        if key not in obs:
            raise CheckpointError(
                f"the policy needs {name!r} but the env gave only {', '.join(sorted(obs))}"
            )
        value = np.asarray(obs[key], dtype=np.float32)
        if value.size != int(np.prod(shape)):
            raise CheckpointError(
                f"{name}: env observation of shape {value.shape} does not fit the policy's "
                f"input shape {tuple(shape)}"
            )
        tensor = torch.from_numpy(np.ascontiguousarray(value.reshape(shape)))
        batch[name] = tensor.unsqueeze(0).to(device)
    return batch


class CheckpointPilot(ScriptedPilot):
    """A loaded LeRobot policy flying the drone through its pre/post-processor pipelines."""

    kind = "policy"

    def __init__(
        self,
        policy: Any,
        preprocessor: Any,
        postprocessor: Any,
        input_shapes: Mapping[str, tuple[int, ...]],
        device: str = "cpu",
    ) -> None:
        self.policy = policy
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        self.input_shapes = dict(input_shapes)
        self.device = device

    def reset(self, env: ExploreEnv) -> None:
        """Clear the policy's action queue and the pipelines' state for a new episode."""
        self.policy.reset()
        self.preprocessor.reset()
        self.postprocessor.reset()

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``select_action`` on the converted observation; a float32 ``(forward, yaw_rate)``."""
        import torch

        batch = observation_batch(obs, self.input_shapes, self.device)
        with torch.inference_mode():
            action = self.postprocessor(self.policy.select_action(self.preprocessor(batch)))
        return np.asarray(action.detach().cpu().numpy(), dtype=np.float32).reshape(-1)[:2]


def _has_device_step(path: Path) -> bool:
    config_file = path / _PREPROCESSOR_FILE
    if not config_file.is_file():
        return False
    steps = json.loads(config_file.read_text()).get("steps", [])
    return any(s.get("registry_name") == "device_processor" for s in steps)


def load_checkpoint_pilot(
    path: str | Path, device: str = "cpu", sample_actions: bool = False
) -> CheckpointPilot:
    """Load the LeRobot checkpoint folder ``path`` (``pretrained_model/``) as a pilot; with
    ``sample_actions`` it draws each action from the policy's distribution (torch's generator)
    instead of taking the deterministic one.

    Reads ``config.json``'s ``type`` (``uav_bc`` or ``uav_sac``, else ``ValueError``), imports
    the LeRobot plugins, loads config, weights and processors through ``lerobot.policies``, and
    moves them to ``device``. Raises ``FileNotFoundError`` / :class:`CheckpointError` with the
    reason.
    """
    path = Path(path)
    read_checkpoint_config(path)
    verify_weights(path)
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    try:
        config = PreTrainedConfig.from_pretrained(path)
        policy_cls = get_policy_class(config.type)
    except ValueError as e:
        raise CheckpointError(f"cannot load the policy in {path}: {e}; {_PLUGIN_HINT}") from e
    config.device = device
    if sample_actions:
        config.sample_actions = True  # both uav_bc and uav_sac have the switch
    policy = policy_cls.from_pretrained(path, config=config)
    policy.to(device)
    policy.eval()
    overrides = {"device_processor": {"device": device}} if _has_device_step(path) else {}
    preprocessor, postprocessor = make_pre_post_processors(
        config, pretrained_path=str(path), preprocessor_overrides=overrides
    )
    shapes = {
        name: tuple(feature.shape)
        for name, feature in config.input_features.items()
        if name.startswith(OBS_PREFIX)
    }
    return CheckpointPilot(policy, preprocessor, postprocessor, shapes, device)
