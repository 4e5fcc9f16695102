"""How the recorded episodes of a policy ended in collisions, and how often it dithered.

Usage::

    uav-eval --policy.path=CKPT --scene=gen:301-324 --starts=1 --workers=1 \
        --record_repo_id=local/rollouts --record_root=ROLLOUTS --output_dir=EVAL
    python -m lab.collision_kinds ROLLOUTS

``ROLLOUTS`` is a dataset written by ``uav-eval --record_repo_id`` (or ``uav-record``): its
provenance says which episodes collided. Each collision is put in one of three kinds by the
last recorded step before it:

- **turning in place**: forward command below 0.15 (the body's corners, 0.39 m from its centre
  against a 0.275 m half-width, swing into a wall beside it);
- **head-on**: the nearest depth in the middle 16 of the 64 rays is under 0.6 m;
- **side swipe**: moving, with the space ahead clear.

Dithering is the share of steps whose yaw command flips sign with both it and the one before
beyond 0.5 in magnitude (a memoryless policy alternating full left and right turns).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Forward command below which the last step counts as turning in place.
TURNING_FORWARD = 0.15
#: Depth (m) in the middle rays below which the collision is head-on.
HEAD_ON_DEPTH = 0.6
#: The middle rays of the 64-ray depth line.
MIDDLE = slice(24, 40)
KINDS = ("turning in place", "head-on", "side swipe")


@dataclass(frozen=True)
class Episode:
    """One recorded episode: where it flew and how it ended."""

    index: int
    scene: str
    collided: bool
    success: bool
    actions: np.ndarray  # (T, 2) forward, yaw rate
    depth_lines: np.ndarray  # (T, 64) m


def dither_rate(actions: np.ndarray) -> float:
    """Share of steps whose yaw command flips sign, it and the one before beyond 0.5."""
    yaw = actions[:, 1]
    if len(yaw) < 2:
        return 0.0
    flips = (np.sign(yaw[1:]) != np.sign(yaw[:-1])) & (np.abs(yaw[1:]) > 0.5)
    flips &= np.abs(yaw[:-1]) > 0.5
    return float(flips.mean())


def collision_kind(actions: np.ndarray, depth_lines: np.ndarray) -> str:
    """The kind (:data:`KINDS`) of a collision from the episode's last step."""
    if actions[-1, 0] < TURNING_FORWARD:
        return KINDS[0]
    if depth_lines[-1, MIDDLE].min() < HEAD_ON_DEPTH:
        return KINDS[1]
    return KINDS[2]


def read_episodes(root: Path) -> list[Episode]:
    """The episodes of the dataset at ``root`` with their provenance outcomes."""
    import pandas as pd

    from uav_lerobot.data.provenance import episode_provenance

    files = sorted((root / "data").rglob("*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root} holds no LeRobot dataset (no data/*.parquet)")
    columns = ["episode_index", "frame_index", "action", "observation.depth_line"]
    frames = pd.concat([pd.read_parquet(f, columns=columns) for f in files])
    episodes = []
    for record in episode_provenance(root):
        if "collided" not in record:
            raise ValueError(f"episode {record['episode_index']} of {root} has no outcome")
        rows = frames[frames.episode_index == record["episode_index"]].sort_values("frame_index")
        episodes.append(
            Episode(
                int(record["episode_index"]),
                str(record.get("scene", "?")),
                bool(record["collided"]),
                bool(record.get("success", False)),
                np.stack(rows["action"].to_numpy()),
                np.stack(rows["observation.depth_line"].to_numpy()),
            )
        )
    return episodes


def report(episodes: Sequence[Episode]) -> str:
    """Markdown: each collision with its kind, the counts, and the dithering by outcome."""
    lines = ["| episode | scene | kind | last forward | middle depth m | side depth m |"]
    lines.append("|---|---|---|---|---|---|")
    kinds: Counter[str] = Counter()
    for e in episodes:
        if not e.collided:
            continue
        kind = collision_kind(e.actions, e.depth_lines)
        kinds[kind] += 1
        last = e.depth_lines[-1]
        side = min(last[:12].min(), last[-12:].min())
        lines.append(
            f"| {e.index} | {e.scene} | {kind} | {e.actions[-1, 0]:.2f} | "
            f"{last[MIDDLE].min():.2f} | {side:.2f} |"
        )
    collided = sum(e.collided for e in episodes)
    lines += ["", f"{collided} of {len(episodes)} episodes collided: "]
    lines[-1] += ", ".join(f"{kinds[k]} {k}" for k in KINDS) + "."
    outcomes = {
        "success": [e for e in episodes if e.success],
        "collision": [e for e in episodes if e.collided],
        "other": [e for e in episodes if not e.success and not e.collided],
    }
    lines += ["", "| outcome | episodes | dithering | mean forward |", "|---|---|---|---|"]
    for name, group in outcomes.items():
        if group:
            dither = np.mean([dither_rate(e.actions) for e in group])
            forward = np.mean([e.actions[:, 0].mean() for e in group])
            lines.append(f"| {name} | {len(group)} | {100 * dither:.1f} % | {forward:.2f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the report of the dataset given; 2 and one line on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", type=Path, help="a dataset recorded by uav-eval --record_repo_id")
    args = parser.parse_args(argv)
    try:
        episodes = read_episodes(args.root)
    except (FileNotFoundError, ValueError) as e:
        print(f"collision_kinds: {e}", file=sys.stderr)
        return 2
    print(report(episodes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
