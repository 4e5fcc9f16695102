"""The LeRobot feature schema of every uav-lerobot dataset, and the frame <-> env conversions.

One frame ``t`` pairs the observation ``o_t`` (with the pose and coverage at that moment) with
the action ``a_t`` taken from it and the outcome of that action (``next.*``), LeRobot's
convention. Encodings (see ``docs/datasets.md``):

- class maps (``observation.images.semantic``, ``observation.occupancy``) are lossless RGB PNG
  ``image`` features through a fixed palette whose red channel alone identifies the class
  (:func:`red_channel_lookup`); LeRobot returns them as float32 ``(3, H, W)`` in [0, 1];
- depth is a 1-channel float32 depth-map ``image`` feature in metres (``is_depth_map``, stored as
  lossless TIFF); LeRobot returns it as float32 ``(1, H, W)`` in ``depth_output_unit`` (mm by
  default);
- everything else is a flat 1-D numeric vector (N-D numeric features are unreliable in 0.6.1).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uav_lerobot.envs.observations import (
    ANGULAR_VELOCITY,
    DEPTH,
    DEPTH_LINE,
    FRONTIER_GUIDE,
    LINEAR_VELOCITY,
    MAP_SIZE,
    OCCUPANCY,
    SEMANTIC,
    SEMANTIC_LINE,
)
from uav_lerobot.mapping.cells import MAP_CLASS_NAMES
from uav_lerobot.scenes.semantics import SEMANTIC_NAMES
from uav_lerobot.sim.spec import DEFAULT_CAMERA

DEPTH_KEY = "observation.images.depth"
SEMANTIC_KEY = "observation.images.semantic"
OCCUPANCY_KEY = "observation.occupancy"
DEPTH_LINE_KEY = "observation.depth_line"
SEMANTIC_LINE_KEY = "observation.semantic_line"
LINEAR_VELOCITY_KEY = "observation.linear_velocity"
ANGULAR_VELOCITY_KEY = "observation.angular_velocity"
FRONTIER_GUIDE_KEY = "observation.frontier_guide"
POSE_KEY = "observation.pose"
ACTION_KEY = "action"
REWARD_KEY = "next.reward"
DONE_KEY = "next.done"
TRUNCATED_KEY = "next.truncated"
SUCCESS_KEY = "next.success"
COVERAGE_KEY = "coverage"

#: Env observation key -> dataset feature key.
OBSERVATION_FEATURES: dict[str, str] = {
    OCCUPANCY: OCCUPANCY_KEY,
    DEPTH_LINE: DEPTH_LINE_KEY,
    SEMANTIC_LINE: SEMANTIC_LINE_KEY,
    DEPTH: DEPTH_KEY,
    SEMANTIC: SEMANTIC_KEY,
    LINEAR_VELOCITY: LINEAR_VELOCITY_KEY,
    ANGULAR_VELOCITY: ANGULAR_VELOCITY_KEY,
    FRONTIER_GUIDE: FRONTIER_GUIDE_KEY,
}

# The storage palettes are part of the on-disk format: never change them (old datasets would
# decode wrongly). They equal today's display colours, and each red value is unique.
SEMANTIC_PALETTE = np.array(
    [(170, 170, 170), (230, 120, 30), (90, 160, 90), (120, 150, 220), (200, 60, 160), (0, 0, 0)],
    dtype=np.uint8,
)
OCCUPANCY_PALETTE = np.array(
    [(220, 40, 40), (30, 30, 30), (235, 235, 235), (128, 128, 128)], dtype=np.uint8
)
#: Dataset key of each class-id image -> its palette (row i = colour of class id i).
CLASS_IMAGE_PALETTES: dict[str, np.ndarray] = {
    SEMANTIC_KEY: SEMANTIC_PALETTE,
    OCCUPANCY_KEY: OCCUPANCY_PALETTE,
}

_H, _W = DEFAULT_CAMERA.height, DEFAULT_CAMERA.width
_RAYS = [f"ray_{i:02d}" for i in range(_W)]
_IMAGE_NAMES = ["height", "width", "channels"]


def _vector(dtype: str, names: list[str]) -> dict[str, Any]:
    return {"dtype": dtype, "shape": (len(names),), "names": names}


def _class_image(shape: tuple[int, int], classes: tuple[str, ...], palette: np.ndarray) -> dict:
    return {
        "dtype": "image",
        "shape": (*shape, 3),
        "names": _IMAGE_NAMES,
        "info": {"encoding": "rgb_palette", "classes": list(classes), "palette": palette.tolist()},
    }


def dataset_features() -> dict[str, dict[str, Any]]:
    """The ``features`` dict passed to ``LeRobotDataset.create`` (every key of DESIGN.md 2)."""
    return {
        DEPTH_KEY: {
            "dtype": "image",
            "shape": (_H, _W, 1),
            "names": _IMAGE_NAMES,
            "info": {"is_depth_map": True, "depth_unit": "m"},
        },
        SEMANTIC_KEY: _class_image((_H, _W), SEMANTIC_NAMES, SEMANTIC_PALETTE),
        OCCUPANCY_KEY: _class_image((MAP_SIZE, MAP_SIZE), MAP_CLASS_NAMES, OCCUPANCY_PALETTE),
        DEPTH_LINE_KEY: _vector("float32", _RAYS),
        SEMANTIC_LINE_KEY: _vector("uint8", _RAYS),
        LINEAR_VELOCITY_KEY: _vector("float32", ["vx", "vy", "vz"]),
        ANGULAR_VELOCITY_KEY: _vector("float32", ["wx", "wy", "wz"]),
        FRONTIER_GUIDE_KEY: _vector("float32", ["cos_bearing", "sin_bearing", "distance"]),
        POSE_KEY: _vector("float32", ["x", "y", "z", "yaw"]),
        ACTION_KEY: _vector("float32", ["forward", "yaw_rate"]),
        REWARD_KEY: _vector("float32", ["reward"]),
        DONE_KEY: _vector("bool", ["done"]),
        TRUNCATED_KEY: _vector("bool", ["truncated"]),
        SUCCESS_KEY: _vector("bool", ["success"]),
        COVERAGE_KEY: _vector("float32", ["coverage"]),
    }


def encode_class_image(ids: np.ndarray, palette: np.ndarray) -> np.ndarray:
    """``(H, W)`` class ids -> ``(H, W, 3)`` uint8 palette colours (``ValueError`` if out of
    range)."""
    ids = np.asarray(ids)
    if ids.size and (ids.min() < 0 or ids.max() >= len(palette)):
        raise ValueError(
            f"class ids must lie in [0, {len(palette) - 1}], got {ids.min()}..{ids.max()}"
        )
    return palette[ids]


def red_channel_lookup(palette: np.ndarray) -> np.ndarray:
    """A 256-entry int64 table: red value (0..255) -> class id, -1 where no class has it.

    What a policy uses to recover ids from LeRobot's float image ``x`` (C, H, W) in [0, 1]:
    ``ids = lut[round(x[0] * 255)]``."""
    lut = np.full(256, -1, dtype=np.int64)
    lut[palette[:, 0]] = np.arange(len(palette))
    return lut


def decode_class_image(image: Any, palette: np.ndarray) -> np.ndarray:
    """A stored class image (LeRobot's float ``(3, H, W)`` in [0, 1], or uint8 ``(H, W, 3)``) ->
    ``(H, W)`` uint8 class ids. Every pixel must be a palette colour exactly (``ValueError``)."""
    rgb = _to_hwc_uint8(image)
    ids = red_channel_lookup(palette)[rgb[..., 0]]
    if (ids < 0).any() or not np.array_equal(palette[np.maximum(ids, 0)], rgb):
        raise ValueError("image holds colours outside the class palette: not a class-id image")
    return ids.astype(np.uint8)


def _to_hwc_uint8(image: Any) -> np.ndarray:
    arr = _numpy(image)
    if arr.dtype != np.uint8:
        arr = np.rint(arr.astype(np.float64) * 255.0).astype(np.uint8)
    if arr.ndim == 3 and arr.shape[0] == 3 and arr.shape[-1] != 3:
        arr = arr.transpose(1, 2, 0)
    return arr


def _numpy(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):  # torch.Tensor, without importing torch here
        value = value.detach().cpu().numpy()
    return np.asarray(value)


def frame_from_step(
    obs: Mapping[str, np.ndarray],
    action: np.ndarray,
    reward: float,
    done: bool,
    success: bool,
    info: Mapping[str, Any],
    truncated: bool = False,
    task: str = "",
) -> dict[str, Any]:
    """The ``add_frame`` dict of one step.

    Args:
        obs, info: the observation and info the action was chosen from (``o_t``: from
            ``reset`` or the previous step); ``info`` gives ``pose`` and ``coverage``.
        action: ``(forward, yaw_rate)``; clipped to the action bounds.
        reward, done, success, truncated: the step's outcome. ``done`` marks the last frame of
            the episode; ``truncated`` that it ended without a terminal state (time limit or the
            pilot's SAVE), so RL can bootstrap.
        task: the episode's task string (LeRobot's ``task``).
    """
    act = np.asarray(action, dtype=np.float32).reshape(2)
    act = np.array([np.clip(act[0], 0.0, 1.0), np.clip(act[1], -1.0, 1.0)], dtype=np.float32)
    return {
        DEPTH_KEY: np.asarray(obs[DEPTH], dtype=np.float32)[..., None],
        SEMANTIC_KEY: encode_class_image(obs[SEMANTIC], SEMANTIC_PALETTE),
        OCCUPANCY_KEY: encode_class_image(obs[OCCUPANCY], OCCUPANCY_PALETTE),
        DEPTH_LINE_KEY: np.asarray(obs[DEPTH_LINE], dtype=np.float32),
        SEMANTIC_LINE_KEY: np.asarray(obs[SEMANTIC_LINE], dtype=np.uint8),
        LINEAR_VELOCITY_KEY: np.asarray(obs[LINEAR_VELOCITY], dtype=np.float32),
        ANGULAR_VELOCITY_KEY: np.asarray(obs[ANGULAR_VELOCITY], dtype=np.float32),
        FRONTIER_GUIDE_KEY: np.asarray(obs[FRONTIER_GUIDE], dtype=np.float32),
        POSE_KEY: np.asarray(info["pose"], dtype=np.float32).reshape(4),
        ACTION_KEY: act,
        REWARD_KEY: np.array([reward], dtype=np.float32),
        DONE_KEY: np.array([bool(done)]),
        TRUNCATED_KEY: np.array([bool(truncated)]),
        SUCCESS_KEY: np.array([bool(success)]),
        COVERAGE_KEY: np.array([info["coverage"]], dtype=np.float32),
        "task": task,
    }


def decode_frame(item: Mapping[str, Any], depth_unit: str = "mm") -> dict[str, np.ndarray]:
    """A ``LeRobotDataset[i]`` item (or a ``frame_from_step`` dict) -> env-style numpy arrays.

    Observations come back under the env's keys (``occupancy`` (64, 64) uint8, ``depth``
    (48, 64) float32 metres, ``semantic`` (48, 64) uint8, ``depth_line``, ``semantic_line``
    uint8, velocities, the frontier guide), plus ``pose``, ``action``, ``reward``, ``done``,
    ``truncated``, ``success`` and ``coverage``. ``depth_unit`` is the unit the item's depth is
    in: the dataset's ``depth_output_unit`` (LeRobot's default ``"mm"``; ``"m"`` for a raw frame).
    Observations the item does not have (a copy made with ``lerobot-edit-dataset
    --operation.type=remove_feature``) are left out.
    """
    if depth_unit not in ("m", "mm"):
        raise ValueError(f"depth_unit must be 'm' or 'mm', got {depth_unit!r}")

    def depth_image(value: Any) -> np.ndarray:
        depth = _numpy(value).astype(np.float32).reshape(_H, _W)
        return depth / np.float32(1000.0) if depth_unit == "mm" else depth

    def flat(dtype: type) -> Callable[[Any], np.ndarray]:
        return lambda value: _numpy(value).astype(dtype).reshape(-1)

    def vec(key: str, dtype: type) -> np.ndarray:
        return flat(dtype)(item[key])

    decoders: dict[str, tuple[str, Callable[[Any], np.ndarray]]] = {
        OCCUPANCY: (OCCUPANCY_KEY, lambda value: decode_class_image(value, OCCUPANCY_PALETTE)),
        DEPTH_LINE: (DEPTH_LINE_KEY, flat(np.float32)),
        SEMANTIC_LINE: (SEMANTIC_LINE_KEY, flat(np.uint8)),
        DEPTH: (DEPTH_KEY, depth_image),
        SEMANTIC: (SEMANTIC_KEY, lambda value: decode_class_image(value, SEMANTIC_PALETTE)),
        LINEAR_VELOCITY: (LINEAR_VELOCITY_KEY, flat(np.float32)),
        ANGULAR_VELOCITY: (ANGULAR_VELOCITY_KEY, flat(np.float32)),
        FRONTIER_GUIDE: (FRONTIER_GUIDE_KEY, flat(np.float32)),
    }
    return {
        **{key: decode(item[name]) for key, (name, decode) in decoders.items() if name in item},
        "pose": vec(POSE_KEY, np.float32),
        "action": vec(ACTION_KEY, np.float32),
        "reward": vec(REWARD_KEY, np.float32),
        "done": vec(DONE_KEY, bool),
        "truncated": vec(TRUNCATED_KEY, bool),
        "success": vec(SUCCESS_KEY, bool),
        "coverage": vec(COVERAGE_KEY, np.float32),
    }


def schema_differences(existing: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """How a dataset's ``features`` (from ``meta/info.json``) differ from :func:`dataset_features`
    (LeRobot's own default features are ignored); empty when they match."""
    from lerobot.utils.constants import DEFAULT_FEATURES

    expected = {k: _normalise(v) for k, v in dataset_features().items()}
    actual = {k: _normalise(v) for k, v in existing.items() if k not in DEFAULT_FEATURES}
    problems = [f"missing feature '{k}'" for k in expected if k not in actual]
    problems += [f"unexpected feature '{k}'" for k in actual if k not in expected]
    for key in expected.keys() & actual.keys():
        for field in ("dtype", "shape", "names", "info"):
            if expected[key].get(field) != actual[key].get(field):
                problems.append(
                    f"'{key}' {field}: dataset has {actual[key].get(field)!r}, "
                    f"this recorder writes {expected[key].get(field)!r}"
                )
    return sorted(problems)


def _normalise(feature: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(feature)
    out["shape"] = list(out.get("shape") or [])
    return out
