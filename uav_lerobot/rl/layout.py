"""Where a fine-tuning run keeps its checkpoints (no torch here: ``uav-finetune`` reads it
before torch loads)."""

from __future__ import annotations

from pathlib import Path

PRETRAINED = "pretrained_model"
TRAINING_STATE = "training_state"
TRAIN_CONFIG = "train_config.json"
BUFFER_FILE = "replay_buffer.npz"
BEST = "best"
BEST_FILE = "best.json"


def checkpoints_dir(output_dir: Path) -> Path:
    """``OUTPUT/checkpoints``."""
    return output_dir / "checkpoints"


def last_checkpoint(output_dir: Path) -> Path:
    """``OUTPUT/checkpoints/last`` resolved; ``FileNotFoundError`` when the run has none."""
    link = checkpoints_dir(output_dir) / "last"
    if not link.exists():
        raise FileNotFoundError(
            f"{link} does not exist: no checkpoint to resume from in {output_dir}"
        )
    return link.resolve()
