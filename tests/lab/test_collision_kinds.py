"""lab/collision_kinds.py: the kinds of a collision, the dithering rate, a recorded dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lab.collision_kinds import collision_kind, dither_rate, main, read_episodes


def _depth(middle: float, side: float) -> np.ndarray:
    line = np.full((1, 64), side, np.float32)
    line[0, 24:40] = middle
    return line


def test_the_last_step_decides_the_kind() -> None:
    turning = np.array([[0.8, 0.0], [0.05, 1.0]], np.float32)
    moving = np.array([[0.05, 1.0], [0.6, 0.0]], np.float32)
    assert collision_kind(turning, _depth(0.3, 0.3)) == "turning in place"
    assert collision_kind(moving, _depth(0.4, 2.0)) == "head-on"
    assert collision_kind(moving, _depth(3.0, 0.3)) == "side swipe"


def test_dithering_counts_full_turns_that_flip_sign() -> None:
    yaw = np.array([1.0, -1.0, 0.9, 0.8, -0.2, 0.7, -0.6])
    actions = np.stack([np.zeros_like(yaw), yaw], axis=1)
    # flips beyond 0.5 on both sides: 1->-1, -1->0.9, 0.7->-0.6 (not 0.8->-0.2, -0.2->0.7)
    assert dither_rate(actions) == pytest.approx(3 / 6)
    assert dither_rate(actions[:1]) == 0.0


@pytest.mark.slow
def test_a_recorded_dataset_is_reported(recorded_tiny_dataset: Path, capsys) -> None:
    episodes = read_episodes(recorded_tiny_dataset)
    assert len(episodes) == 2
    assert all(e.actions.shape == (len(e.depth_lines), 2) for e in episodes)
    assert main([str(recorded_tiny_dataset)]) == 0
    out = capsys.readouterr().out
    collided = sum(e.collided for e in episodes)
    assert f"{collided} of 2 episodes collided" in out and "| outcome | episodes |" in out


def test_a_folder_without_a_dataset_is_one_line(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds no LeRobot dataset" in err and len(err.splitlines()) == 1
