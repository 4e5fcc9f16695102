"""Augment an expert dataset: left-right mirrored copies and copies with noisy expert actions.

The thesis mirrors "every image, line and map left-right and negates the yaw rate" and adds
noise to the expert actions. :func:`augment_dataset` writes a NEW dataset holding, for every
source episode, the original, its mirror image (``flip``) and ``noise_copies`` copies with
Gaussian action noise of each (``noise(std=...)``, ``flip+noise(std=...)``), in that order per
source episode. Episodes are written through the recorder's crash-safe
:class:`~uav_lerobot.data.recorder.DatasetRecorder` (each one committed, stats recomputed by
LeRobot) with their provenance, so an interrupted run loses at most the episode in progress
and ``resume=True`` completes it; the source is only read. See ``docs/augmentation.md``.

The array transforms, :func:`flip_frame` and :func:`add_action_noise`, work on env-style
decoded frames (:func:`~uav_lerobot.data.features.decode_frame`).
"""

from __future__ import annotations

import json
import shutil
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from uav_lerobot.data.features import decode_frame, frame_from_step, schema_differences
from uav_lerobot.data.provenance import episode_provenance, provenance_task
from uav_lerobot.data.recorder import DatasetRecorder, RecorderError, default_root
from uav_lerobot.envs.observations import (
    ANGULAR_VELOCITY,
    DEPTH,
    DEPTH_LINE,
    FRONTIER_GUIDE,
    LINEAR_VELOCITY,
    OCCUPANCY,
    SEMANTIC,
    SEMANTIC_LINE,
)

#: Keys whose last axis runs left -> right across the drone's view (reversed by a flip).
_LEFT_RIGHT_KEYS = (DEPTH, SEMANTIC, OCCUPANCY, DEPTH_LINE, SEMANTIC_LINE)
#: Sign of each component under the mirror y -> -y (linear: vx, vy, vz; angular, a pseudovector:
#: wx, wy, wz; frontier guide: cos, sin of its bearing, distance; pose: x, y, z, yaw; action:
#: forward, yaw rate).
_SIGNS: dict[str, tuple[float, ...]] = {
    LINEAR_VELOCITY: (1.0, -1.0, 1.0),
    ANGULAR_VELOCITY: (-1.0, 1.0, -1.0),
    FRONTIER_GUIDE: (1.0, -1.0, 1.0),
    "pose": (1.0, -1.0, 1.0, -1.0),
    "action": (1.0, -1.0),
}
#: Action bounds: forward in [0, 1], yaw rate in [-1, 1].
ACTION_LOW = np.array([0.0, -1.0], dtype=np.float32)
ACTION_HIGH = np.array([1.0, 1.0], dtype=np.float32)
NONE = "none"
FLIP = "flip"


class AugmentError(Exception):
    """Augmentation cannot start; ``str(err)`` is a one-line message for the user."""


# ------------------------------------------------------------------ array transforms
def flip_frame(frame: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Mirror one env-style frame left-right about the drone's forward axis.

    Images, lines and the occupancy map have their last axis (columns, left to right)
    reversed; the yaw rate, the lateral velocity ``vy``, the roll and yaw rates ``wx``/``wz``,
    the sine of the frontier guide's bearing and the pose's ``y`` and ``yaw`` are negated (the
    pose is then the pose in the mirrored scene, see
    :func:`uav_lerobot.scenes.transforms.mirror_floor_plan`). Every other key
    (reward, done, success, coverage...) is copied unchanged. Leading batch axes are allowed.
    Flipping twice gives the frame back.
    """
    out: dict[str, np.ndarray] = {}
    for key, value in frame.items():
        arr = np.asarray(value)
        if key in _LEFT_RIGHT_KEYS:
            out[key] = arr[..., ::-1].copy()
        elif key in _SIGNS:
            out[key] = (arr * np.asarray(_SIGNS[key], dtype=arr.dtype)).astype(arr.dtype)
        else:
            out[key] = arr.copy()
    return out


def add_action_noise(actions: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    """``actions`` (..., 2) plus Gaussian noise of standard deviation ``std`` on both dims,
    clipped to the action bounds (forward [0, 1], yaw rate [-1, 1]); float32."""
    if std < 0:
        raise ValueError(f"the noise std must be >= 0, got {std}")
    actions = np.asarray(actions, dtype=np.float32)
    noisy = actions + rng.normal(0.0, std, actions.shape).astype(np.float32)
    return np.clip(noisy, ACTION_LOW, ACTION_HIGH)


def mirror_spawn(spawn: Sequence[float]) -> list[float]:
    """A provenance spawn ``[x, y, z, yaw]`` (or ``[x, y, yaw]``) -> the spawn in the mirrored
    scene (``y`` and ``yaw`` negated)."""
    values = [float(v) for v in spawn]
    values[1] = -values[1] + 0.0  # + 0.0: no negative zeros in the provenance
    values[-1] = -values[-1] + 0.0
    return values


def augmentation_label(flip: bool, noise_std: float | None) -> str:
    """The provenance ``augmentation`` of a copy: ``none``, ``flip``, ``noise(std=S)`` or
    ``flip+noise(std=S)``."""
    parts = ([FLIP] if flip else []) + ([f"noise(std={noise_std:g})"] if noise_std else [])
    return "+".join(parts) or NONE


# ------------------------------------------------------------------ dataset
@dataclass(frozen=True)
class Variant:
    """One output copy of a source episode: mirrored or not, and which noisy copy (or none)."""

    flip: bool
    noise_copy: int | None = None

    def label(self, noise_std: float) -> str:
        """Its provenance ``augmentation``."""
        return augmentation_label(self.flip, noise_std if self.noise_copy is not None else None)


def variants(flip: bool, action_noise: float, noise_copies: int) -> list[Variant]:
    """The copies written per source episode, in order: the original, its mirror image, then
    each noisy copy of the original followed by (with ``flip``) a noisy copy of the mirror."""
    flips = [False, True] if flip else [False]
    out = [Variant(f) for f in flips]
    if action_noise > 0:
        out += [Variant(f, c) for c in range(noise_copies) for f in flips]
    return out


@dataclass(frozen=True)
class AugmentSummary:
    """What :func:`augment_dataset` produced: the output dataset's episodes (``written`` of
    them in this run) and frames, and its episode count per augmentation label."""

    root: Path
    source_episodes: int
    episodes: int
    written: int
    frames: int
    by_augmentation: dict[str, int]


#: Provenance fields that identify an output episode (checked when resuming).
_IDENTITY = ("source_repo_id", "source_episode", "augmentation", "noise_seed")


def _check_roots(src: Path, out: Path, overwrite: bool, resume: bool) -> bool:
    """Check the source and output paths; True if ``out`` must be cleared (``overwrite``)."""
    if not (src / "meta/info.json").is_file():
        raise AugmentError(
            f"no LeRobot dataset at {src} (no meta/info.json); check --repo-id/--root"
        )
    s, o = src.resolve(), out.resolve()
    if s == o or s in o.parents or o in s.parents:
        raise AugmentError(
            f"the output {out} must lie outside the source dataset {src} (and not hold it)"
        )
    if overwrite and resume:
        raise AugmentError("--overwrite=true and --resume=true exclude each other")
    if resume or not out.exists() or (out.is_dir() and not any(out.iterdir())):
        return False
    if not overwrite:
        raise AugmentError(
            f"{out} already exists and is not empty: pass --overwrite=true to replace it, "
            "--resume=true to complete an interrupted run, or choose another "
            "--out-repo-id/--out-root"
        )
    return True


def _source_records(root: Path) -> list[dict[str, Any]]:
    """The source's provenance, checked: complete schema, no augmented episodes."""
    info = json.loads((root / "meta/info.json").read_text())
    if problems := schema_differences(info.get("features", {})):
        raise AugmentError(
            f"{root} is not a uav-lerobot dataset: {'; '.join(problems[:3])}"
            f"{'; ...' if len(problems) > 3 else ''}"
        )
    records = episode_provenance(root)
    augmented = [r["episode_index"] for r in records if r.get("augmentation", NONE) != NONE]
    if augmented:
        raise AugmentError(
            f"{root} already holds augmented episodes ({augmented[:5]}"
            f"{'...' if len(augmented) > 5 else ''}): augment the un-augmented recording"
        )
    return records


def _successful(records: list[dict[str, Any]], root: Path) -> list[dict[str, Any]]:
    """The records whose outcome is a success; an error when outcomes are missing or none
    succeeded."""
    unknown = [r["episode_index"] for r in records if "success" not in r]
    if unknown:
        raise AugmentError(
            f"{root}: episodes {unknown[:5]}{'...' if len(unknown) > 5 else ''} have no recorded "
            "outcome (meta/uav_provenance.json), so --successful-only cannot choose"
        )
    kept = [r for r in records if r["success"]]
    if not kept:
        raise AugmentError(f"{root}: no episode reached the coverage goal")
    return kept


def _provenance(
    record: Mapping[str, Any], v: Variant, repo_id: str, action_noise: float, seed: int
) -> dict[str, Any]:
    """The output episode's provenance: the source's, with the augmentation fields."""
    prov = {k: val for k, val in record.items() if k not in ("episode_index", "task")}
    source = int(record["episode_index"])
    prov.update(augmentation=v.label(action_noise), source_repo_id=repo_id, source_episode=source)
    if v.flip and prov.get("spawn") is not None:
        prov["spawn"] = mirror_spawn(prov["spawn"])
    if v.noise_copy is not None:
        prov.update(noise_std=action_noise, noise_seed=[seed, source, v.noise_copy, int(v.flip)])
    return prov


def _check_resumable(out: Path, done: Sequence[Mapping[str, Any]], plan: list[dict]) -> None:
    """The episodes already in ``out`` must be the plan's first ones."""
    for i, rec in enumerate(done):
        if i >= len(plan) or any(rec.get(k) != plan[i].get(k) for k in _IDENTITY):
            raise AugmentError(
                f"{out} episode {i} was not written by this augmentation (other source or "
                "settings): pass --overwrite=true to replace the dataset"
            )


def _episode_frames(ds: Any, episode: int) -> list[dict[str, np.ndarray]]:
    ep = ds.meta.episodes[episode]
    rows = range(int(ep["dataset_from_index"]), int(ep["dataset_to_index"]))
    return [decode_frame(ds[i], depth_unit="m") for i in rows]


def _dataset_frame(frame: Mapping[str, np.ndarray], task: str) -> dict[str, Any]:
    return frame_from_step(
        frame,
        frame["action"],
        float(frame["reward"][0]),
        done=bool(frame["done"][0]),
        success=bool(frame["success"][0]),
        info={"pose": frame["pose"], "coverage": float(frame["coverage"][0])},
        truncated=bool(frame["truncated"][0]),
        task=task,
    )


def _copy(
    frames: list[dict[str, np.ndarray]], v: Variant, action_noise: float, noise_seed: list[int]
) -> list[dict[str, np.ndarray]]:
    """The frames of variant ``v`` of a source episode; noise from ``default_rng(noise_seed)``."""
    out = [flip_frame(f) for f in frames] if v.flip else frames
    if v.noise_copy is None:
        return out
    rng = np.random.default_rng(noise_seed)
    actions = add_action_noise(np.stack([f["action"] for f in out]), action_noise, rng)
    return [{**f, "action": a} for f, a in zip(out, actions, strict=True)]


def augment_dataset(
    repo_id: str,
    out_repo_id: str,
    root: str | Path | None = None,
    out_root: str | Path | None = None,
    flip: bool = True,
    action_noise: float = 0.0,
    noise_copies: int = 1,
    seed: int = 0,
    overwrite: bool = False,
    resume: bool = False,
    progress: bool = True,
    successful_only: bool = False,
) -> AugmentSummary:
    """Write the augmented copy of dataset ``repo_id`` (at ``root``) as ``out_repo_id`` (at
    ``out_root``, default ``$HF_LEROBOT_HOME/<out_repo_id>``); see the module docstring.

    Args:
        flip: add the mirror image of every episode.
        action_noise: std of the Gaussian noise added to both action dims of each noisy copy
            (0: no noisy copies); noisy actions are clipped to the action bounds.
        noise_copies: noisy copies per episode (and per mirror image).
        seed: base seed of the noise (the same seed gives the same dataset).
        overwrite: replace a non-empty ``out_root`` (else :class:`AugmentError`).
        resume: complete an interrupted run: keep the episodes already in ``out_root`` (they
            must be this run's first ones) and write the rest.
        progress: show a progress bar over the episodes.
        successful_only: copy only the source episodes whose recorded outcome is a success
            (the coverage goal reached); the others are left out of the output.

    Each episode's provenance is its source's (scene, expert, seed, outcome...) with
    ``augmentation`` set, the spawn mirrored for flipped copies, and ``source_repo_id``,
    ``source_episode`` (and ``noise_std``/``noise_seed`` for noisy copies) added.
    """
    if action_noise < 0:
        raise AugmentError(f"--action-noise must be >= 0, got {action_noise}")
    if action_noise > 0 and noise_copies < 1:
        raise AugmentError(f"--noise-copies must be >= 1 with --action-noise, got {noise_copies}")
    if not flip and action_noise == 0:
        raise AugmentError("nothing to do: pass --flip=true and/or --action-noise=STD > 0")
    src = Path(root) if root is not None else default_root(repo_id)
    out = Path(out_root) if out_root is not None else default_root(out_repo_id)
    clear = _check_roots(src, out, overwrite, resume)
    records = _source_records(src)
    if successful_only:
        records = _successful(records, src)
    if clear and out.is_dir():
        shutil.rmtree(out)
    elif clear:
        out.unlink()
    todo = variants(flip, action_noise, noise_copies)
    jobs = [(r, v, _provenance(r, v, repo_id, action_noise, seed)) for r in records for v in todo]
    counts = dict(Counter(p["augmentation"] for _, _, p in jobs))

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=src, depth_output_unit="m", video_backend="pyav")
    bar = tqdm(total=len(jobs), desc=f"augment {repo_id}", unit="episode", disable=not progress)
    written = 0
    try:
        with DatasetRecorder(out_repo_id, out, resume=resume) as recorder:
            done = [recorder.provenance.get(i, {}) for i in range(recorder.num_episodes)]
            _check_resumable(out, done, [p for _, _, p in jobs])
            bar.update(len(done))
            frames: tuple[int, list[dict[str, np.ndarray]]] = (-1, [])
            for record, v, prov in jobs[len(done) :]:
                index = int(record["episode_index"])
                if frames[0] != index:
                    frames = (index, _episode_frames(ds, index))
                task = provenance_task(record["task"], prov)  # the task text, then provenance
                for frame in _copy(frames[1], v, action_noise, prov.get("noise_seed", [])):
                    recorder.add_frame(_dataset_frame(frame, task))
                recorder.save_episode(prov)
                written += 1
                bar.update(1)
    except RecorderError as err:
        raise AugmentError(str(err)) from err
    finally:
        bar.close()
    total_frames = json.loads((out / "meta/info.json").read_text())["total_frames"]
    return AugmentSummary(out, len(records), len(jobs), written, total_frames, counts)
