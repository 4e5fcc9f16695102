"""``uav-augment``: write a mirrored and/or action-noise augmented copy of a dataset.

Example::

    uav-augment --repo-id=local/uav_expert --flip=true --action-noise=0.05 \\
                --out-repo-id=local/uav_expert_aug

Options may be spelled ``--repo-id`` or ``--repo_id`` (draccus). See ``docs/augmentation.md``.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from uav_lerobot.cli_args import parse_config
from uav_lerobot.data.augment import AugmentError, AugmentSummary, augment_dataset

logger = logging.getLogger(__name__)


@dataclass
class AugmentConfig:
    """Write a NEW dataset holding every episode of --repo-id, its left-right mirror image
    (--flip: images, lines and map mirrored, yaw rate, vy, wx, wz, the frontier guide's sine and
    pose y/yaw negated) and --noise-copies copies with Gaussian noise of std --action-noise on
    both actions (clipped to [0,1] x [-1,1]) of the original and of the mirror image. Each
    episode keeps its provenance (augmentation none | flip | noise(std=S) | flip+noise(std=S),
    source episode, mirrored spawn); LeRobot recomputes the stats. The source is never modified.
    Each episode is committed as written: after Ctrl-C or kill -9, --resume=true completes the
    run. Dashes work too (--repo-id = --repo_id). Example: uav-augment
    --repo-id=local/uav_expert --flip=true --action-noise=0.05
    --out-repo-id=local/uav_expert_aug
    """

    # Source dataset id; it lives in --root.
    repo_id: str = "local/uav_expert"
    # Source dataset directory (default: $HF_LEROBOT_HOME/<repo_id>, like LeRobot).
    root: str | None = None
    # Output dataset id (default: <repo_id>_aug); it lives in --out-root.
    out_repo_id: str | None = None
    # Output dataset directory (default: $HF_LEROBOT_HOME/<out_repo_id>).
    out_root: str | None = None
    # Add the left-right mirror image of every episode.
    flip: bool = True
    # Std of the Gaussian noise added to both actions of the noisy copies (0: no noisy copies).
    action_noise: float = 0.0
    # Noisy copies per episode (and per mirror image).
    noise_copies: int = 1
    # Seed of the action noise (the same seed writes the same dataset).
    seed: int = 0
    # Replace an existing, non-empty --out-root.
    overwrite: bool = False
    # Complete an interrupted run (same options): keep the episodes already written.
    resume: bool = False
    # Show a progress bar over the written episodes.
    progress: bool = True
    # Copy only the episodes that reached the coverage goal (their recorded outcome).
    successful_only: bool = False


def run(cfg: AugmentConfig) -> AugmentSummary:
    """Augment what ``cfg`` asks for (see :class:`AugmentConfig`)."""
    out_repo_id = cfg.out_repo_id or f"{cfg.repo_id}_aug"
    summary = augment_dataset(
        cfg.repo_id,
        out_repo_id,
        root=cfg.root,
        out_root=cfg.out_root,
        flip=cfg.flip,
        action_noise=cfg.action_noise,
        noise_copies=cfg.noise_copies,
        seed=cfg.seed,
        overwrite=cfg.overwrite,
        resume=cfg.resume,
        progress=cfg.progress,
        successful_only=cfg.successful_only,
    )
    counts = ", ".join(f"{n} {label}" for label, n in summary.by_augmentation.items())
    logger.info(
        "%s: %d episodes (%s; %d written now), %d frames from %d source episodes, at %s",
        out_repo_id,
        summary.episodes,
        counts,
        summary.written,
        summary.frames,
        summary.source_episodes,
        summary.root,
    )
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uav-augment``; returns the exit status (2 on a usage error)."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    cfg = parse_config(AugmentConfig, sys.argv[1:] if argv is None else argv, prog="uav-augment")
    try:
        run(cfg)
    except AugmentError as err:
        print(f"uav-augment: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "uav-augment: interrupted; the episodes written so far are complete: "
            "rerun the same command with --resume=true to finish",
            file=sys.stderr,
        )
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
