"""A ``uav_bc`` / ``uav_sac`` actor as one ONNX file that flies without PyTorch or LeRobot.

The graph takes the env's observation arrays as they come off the sensors and the map (class
maps as uint8 ids, the depth line in metres, velocities in m/s and rad/s), does the policy's
preprocessing inside (one-hot class maps and lines, depth line / sensor range, velocities
normalised with the checkpoint's statistics) and returns the deterministic action
``(B, 2)``: forward in [0, 1] and yaw rate in [-1, 1]. The file's metadata documents every
input (name, shape, dtype, range) and the observation set, so :class:`OnnxActor` can refuse
observations the file was not exported for.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Policy types an ONNX file can be exported from.
EXPORTABLE_TYPES = ("uav_bc", "uav_sac")
ACTION_NAME = "action"
METADATA_KEY = "uav_lerobot"


class ExportError(ValueError):
    """A checkpoint cannot be exported, or an ONNX file cannot be flown; one line for the user."""


def input_description(observations: str) -> list[dict[str, Any]]:
    """The graph's inputs for observation set ``observations``, in the graph's order: name,
    shape (``"batch"`` first), dtype and range (the env's observation space)."""
    from lerobot_policy_uav.observations import input_specs

    from uav_lerobot.envs.observations import observation_space

    specs = input_specs(observations)
    space = observation_space(tuple(s.env_key for s in specs))
    described = []
    for spec in specs:
        box = space[spec.env_key]
        low, high = float(np.min(box.low)), float(np.max(box.high))
        if spec.num_classes:
            value_range = f"class ids 0..{spec.num_classes - 1}"
        elif np.isfinite(low) and np.isfinite(high):
            value_range = f"{low:g}..{high:g}"
        else:
            value_range = "any finite value"
        described.append(
            {
                "name": spec.env_key,
                "shape": ["batch", *box.shape],
                "dtype": str(np.dtype(box.dtype)),
                "range": value_range,
                "description": spec.description,
            }
        )
    return described


def _onboard_module(policy: Any, preprocessor: Any) -> Any:
    """``torch.nn.Module``: env arrays (positional, in :func:`input_description` order) ->
    deterministic action, with the preprocessing of ``preprocessor`` inside."""
    import torch
    from lerobot.processor import NormalizerProcessorStep
    from lerobot_policy_uav.clearance import CLEARANCE_KEY, occupancy_clearance
    from lerobot_policy_uav.observations import input_specs, network_shape
    from lerobot_policy_uav.processor_uav_bc import UAVObservationProcessorStep

    from uav_lerobot.envs.observations import OCCUPANCY

    config = policy.config
    specs = input_specs(config.observations)
    normaliser = next(
        (s for s in preprocessor.steps if isinstance(s, NormalizerProcessorStep)), None
    )
    encoding = next(s for s in preprocessor.steps if isinstance(s, UAVObservationProcessorStep))
    map_pool = encoding.map_pool
    clearance_sectors = encoding.clearance_sectors
    stats = {}
    for spec in specs:
        if spec.kind == "vector":
            entry = normaliser._tensor_stats[spec.dataset_key]
            stats[spec.dataset_key] = (
                entry["mean"].float().cpu(),
                entry["std"].float().cpu() + normaliser.eps,
            )

    class OnboardActor(torch.nn.Module):
        """Preprocessing + the actor's deterministic action."""

        def __init__(self) -> None:
            super().__init__()
            self.actor = policy.actor
            for spec in specs:
                if spec.num_classes:
                    self.register_buffer(f"eye_{spec.env_key}", torch.eye(spec.num_classes))
                if spec.dataset_key in stats:
                    mean, scale = stats[spec.dataset_key]
                    self.register_buffer(f"mean_{spec.env_key}", mean)
                    self.register_buffer(f"scale_{spec.env_key}", scale)

        def forward(self, *arrays: torch.Tensor) -> torch.Tensor:
            inputs = {}
            for spec, value in zip(specs, arrays, strict=True):
                if spec.num_classes:
                    eye = getattr(self, f"eye_{spec.env_key}")
                    one_hot = torch.nn.functional.embedding(value.long(), eye)
                    # (B, *S, C) -> (B, C, *S), spelled out (ONNX has no negative perm)
                    rank = one_hot.dim()
                    encoded = one_hot.permute(0, rank - 1, *range(1, rank - 1))
                    if network_shape(spec, map_pool) != spec.shape:  # 2x2-block fractions
                        encoded = torch.nn.functional.avg_pool2d(encoded, map_pool)
                    if spec.env_key == OCCUPANCY and clearance_sectors:
                        inputs[CLEARANCE_KEY] = occupancy_clearance(value, clearance_sectors)
                elif spec.kind == "depth_line":
                    encoded = value.float() / config.depth_max_m
                elif spec.kind == "bounded_vector":
                    encoded = value.float()
                else:
                    mean = getattr(self, f"mean_{spec.env_key}")
                    encoded = (value.float() - mean) / getattr(self, f"scale_{spec.env_key}")
                inputs[spec.dataset_key] = encoded
            return self.actor.deterministic(inputs)

    return OnboardActor().eval()


def example_inputs(observations: str, batch: int = 1, seed: int = 0) -> list[np.ndarray]:
    """Random arrays of the graph's inputs (in range), for tracing and checks."""
    from uav_lerobot.envs.observations import observation_space

    names = [d["name"] for d in input_description(observations)]
    space = observation_space(tuple(names))
    space.seed(seed)
    return [np.stack([space[n].sample() for _ in range(batch)]) for n in names]


def random_flight(
    observations: str, steps: int, scene: str = "train_1", seed: int = 0
) -> list[dict[str, np.ndarray]]:
    """``steps`` env observations of a uniformly random flight on ``scene`` (a new episode
    when one ends): real inputs to check and time an exported file on."""
    from uav_lerobot.envs.explore_env import ExploreEnv

    env = ExploreEnv(scene=scene, observations=observations)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    frames = []
    while len(frames) < steps:
        frames.append(obs)
        action = rng.uniform([0.0, -1.0], [1.0, 1.0]).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + len(frames))
    return frames


def export_onnx(checkpoint: str | Path, out: str | Path, opset: int = 17) -> Path:
    """Write the deterministic actor of the ``uav_bc`` / ``uav_sac`` checkpoint folder
    ``checkpoint`` to ``out`` (see the module docstring); returns ``out``. Raises
    :class:`ExportError` for another policy type or head, ``FileNotFoundError`` for a missing
    folder."""
    import onnx
    import torch

    from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot, read_checkpoint_config

    checkpoint, out = Path(checkpoint), Path(out)
    policy_type = read_checkpoint_config(checkpoint)["type"]
    if policy_type not in EXPORTABLE_TYPES:
        raise ExportError(
            f"{checkpoint}: policy type {policy_type!r} cannot be exported; uav-export takes "
            f"{' or '.join(EXPORTABLE_TYPES)} checkpoints"
        )
    pilot = load_checkpoint_pilot(checkpoint)
    policy = pilot.policy
    observations = policy.config.observations
    module = _onboard_module(policy, pilot.preprocessor)
    described = input_description(observations)
    names = [d["name"] for d in described]
    example = tuple(torch.from_numpy(a) for a in example_inputs(observations, batch=2))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with warnings.catch_warnings():  # the TorchScript exporter needs no onnxscript; it says
        warnings.simplefilter("ignore", DeprecationWarning)  # it is the legacy one
        torch.onnx.export(
            module,
            example,
            str(tmp),
            input_names=names,
            output_names=[ACTION_NAME],
            dynamic_axes={n: {0: "batch"} for n in [*names, ACTION_NAME]},
            opset_version=opset,
            dynamo=False,
        )
    model = onnx.load(str(tmp))
    metadata = {
        "policy_type": policy_type,
        "observations": observations,
        "inputs": described,
        "output": {
            "name": ACTION_NAME,
            "shape": ["batch", 2],
            "dtype": "float32",
            "range": "forward 0..1, yaw_rate -1..1",
        },
        "checkpoint": checkpoint.name,
    }
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(metadata)
    onnx.save(model, str(tmp))
    tmp.replace(out)
    return out


class OnnxActor:
    """An exported file flown with onnxruntime on the CPU (one intra-op thread by default)."""

    def __init__(self, path: str | Path, threads: int = 1) -> None:
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(
                str(path), options, providers=["CPUExecutionProvider"]
            )
        except Exception as e:  # onnxruntime raises its own types for any unreadable file
            raise ExportError(f"{path} is not an ONNX model: {str(e).splitlines()[0]}") from e
        meta = self.session.get_modelmeta().custom_metadata_map.get(METADATA_KEY)
        if meta is None:
            raise ExportError(f"{path} is an ONNX model but not one uav-export wrote")
        self.metadata: dict[str, Any] = json.loads(meta)
        self.observations: str = self.metadata["observations"]
        self.inputs = self.metadata["inputs"]

    def check_observations(self, observations: str) -> None:
        """Refuse flying the file on observation set ``observations`` if it was exported for
        another."""
        if observations != self.observations:
            raise ExportError(
                f"the ONNX policy was exported for observations={self.observations}, not "
                f"{observations}"
            )

    def act_batch(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Actions ``(B, 2)`` for a batch of env observations (arrays with a batch axis)."""
        feed = {}
        for entry in self.inputs:
            name = entry["name"]
            if name not in obs:
                raise ExportError(
                    f"the ONNX policy (observations={self.observations}) needs {name!r}; the "
                    f"observation has {', '.join(sorted(obs))}"
                )
            feed[name] = np.ascontiguousarray(obs[name], dtype=entry["dtype"])
        return self.session.run([ACTION_NAME], feed)[0]

    def act(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """The action ``(2,)`` for one env observation."""
        return self.act_batch({k: np.asarray(v)[None] for k, v in obs.items()})[0]
