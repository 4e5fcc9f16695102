"""Checkpoints of a fine-tuning run, in LeRobot's layout.

``OUTPUT/checkpoints/<env steps, 9 digits>/``:

- ``pretrained_model/``: the ``uav_sac`` policy (``config.json``, ``model.safetensors`` with
  actor, critics, target critics and temperature), its pre/post-processors and
  ``train_config.json``: what ``uav-eval`` / ``lerobot-eval --policy.path`` load;
- ``training_state/``: ``state.pt`` (the three optimisers, numpy and torch RNG states,
  counters) and, for the newest checkpoint only, ``replay_buffer.npz`` (older checkpoints'
  buffers are deleted to save disk: a run resumes from ``last``).

``OUTPUT/checkpoints/last`` is a relative symlink to the newest one. ``OUTPUT/checkpoints/best``
holds the policy of the best periodic evaluation so far (``pretrained_model/`` and
``best.json``: its env steps and evaluation figures), replaced whenever an evaluation beats it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.layout import (
    BEST,
    BEST_FILE,
    BUFFER_FILE,
    PRETRAINED,
    TRAIN_CONFIG,
    TRAINING_STATE,
    checkpoints_dir,
)
from uav_lerobot.rl.policy import PolicyBundle
from uav_lerobot.rl.sac import SACUpdater


def save_checkpoint(
    output_dir: Path,
    env_steps: int,
    bundle: PolicyBundle,
    updater: SACUpdater,
    counters: dict[str, Any],
    rng: np.random.Generator,
    config: Any,
    buffer: ReplayBuffer | None,
) -> Path:
    """Write checkpoint ``env_steps`` and point ``last`` at it; returns its folder."""
    root = checkpoints_dir(output_dir)
    folder = root / f"{env_steps:09d}"
    model_dir, state_dir = folder / PRETRAINED, folder / TRAINING_STATE
    model_dir.mkdir(parents=True, exist_ok=True)
    state_dir.mkdir(parents=True, exist_ok=True)
    bundle.policy.save_pretrained(model_dir)
    bundle.preprocessor.save_pretrained(model_dir)
    bundle.postprocessor.save_pretrained(model_dir)
    (model_dir / TRAIN_CONFIG).write_text(json.dumps(_jsonable(config), indent=2))
    torch.save(
        {
            "optimizers": {k: o.state_dict() for k, o in updater.optimizers().items()},
            "numpy_rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "counters": dict(counters),
        },
        state_dir / "state.pt",
    )
    if buffer is not None:
        for old in root.glob(f"*/{TRAINING_STATE}/{BUFFER_FILE}"):
            old.unlink()
        buffer.save(state_dir / BUFFER_FILE)
    link = root / "last"
    tmp = root / ".last.tmp"
    tmp.unlink(missing_ok=True)
    os.symlink(folder.name, tmp)
    os.replace(tmp, link)
    return folder


def save_best(output_dir: Path, bundle: PolicyBundle, record: dict[str, Any]) -> Path:
    """Write the policy to ``checkpoints/best/pretrained_model`` (replacing what was there, via a
    temporary folder so an interrupted save leaves the old best) with ``best.json`` = ``record``;
    returns the ``pretrained_model`` folder."""
    root = checkpoints_dir(output_dir)
    tmp = root / ".best.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    model_dir = tmp / PRETRAINED
    model_dir.mkdir(parents=True)
    for part in (bundle.policy, bundle.preprocessor, bundle.postprocessor):
        part.save_pretrained(model_dir)
    (tmp / BEST_FILE).write_text(json.dumps(record, indent=2) + "\n")
    best = root / BEST
    if best.exists():
        shutil.rmtree(best)
    os.replace(tmp, best)
    return best / PRETRAINED


def drop_best_after(output_dir: Path, env_steps: int) -> None:
    """Remove ``checkpoints/best`` if it is from after ``env_steps`` (a resumed run goes on from
    an earlier checkpoint, and the evaluations after it are dropped with their CSV rows)."""
    best = checkpoints_dir(output_dir) / BEST
    record = best / BEST_FILE
    if record.exists() and json.loads(record.read_text())["env_steps"] > env_steps:
        shutil.rmtree(best)


def load_training_state(
    folder: Path, updater: SACUpdater, rng: np.random.Generator, buffer: ReplayBuffer
) -> tuple[dict[str, Any], bool]:
    """Restore optimisers, RNG states and (when saved) the buffer from checkpoint ``folder``;
    returns the saved counters and whether the buffer was restored."""
    state = torch.load(folder / TRAINING_STATE / "state.pt", weights_only=False)
    for name, optimizer in updater.optimizers().items():
        optimizer.load_state_dict(state["optimizers"][name])
    rng.bit_generator.state = state["numpy_rng"]
    torch.set_rng_state(state["torch_rng"])
    buffer_file = folder / TRAINING_STATE / BUFFER_FILE
    if buffer_file.exists():
        buffer.load(buffer_file)
        return state["counters"], True
    return state["counters"], False


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    return value
