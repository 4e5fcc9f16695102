"""The thesis's exploration reward (eq. 4.3) and its terms.

    r = 0.1 * new_cells - 100 * collision + 150 * [coverage >= 80 %] + 10 * new_room
        - 0.01 * idle

``new_cells`` counts explorable cells observed for the first time this step; ``idle`` means both
normalised actions are below 0.1 in magnitude; the success bonus is paid once, on the step whose
coverage first reaches 80 %.

The footprint shield's term, for envs flown through it, is the shield wrapper's
(:mod:`uav_lerobot.experts.shield_wrapper`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms and the success goal (thesis defaults)."""

    new_cell: float = 0.1
    collision: float = 100.0
    success: float = 150.0
    new_room: float = 10.0
    idle: float = 0.01
    idle_threshold: float = 0.1
    success_coverage: float = 0.8
    # Go on past ``success_coverage`` (the episode then ends only at a collision or the time
    # limit; the bonus is still paid once) instead of terminating there as the thesis does.
    continue_past_goal: bool = False


def is_idle(forward: float, yaw_rate: float, threshold: float) -> bool:
    """Whether both normalised actions are below ``threshold`` in magnitude."""
    return abs(forward) < threshold and abs(yaw_rate) < threshold


def reward_terms(
    weights: RewardWeights,
    new_cells: int,
    collided: bool,
    reached_goal: bool,
    new_room: bool,
    idle: bool,
) -> dict[str, float]:
    """Each weighted term of the reward; their sum is the step reward. ``reached_goal``: the
    coverage reached ``weights.success_coverage`` for the first time this step."""
    return {
        "new_cells": weights.new_cell * new_cells,
        "collision": -weights.collision * float(collided),
        "success": weights.success * float(reached_goal),
        "new_room": weights.new_room * float(new_room),
        "idle": -weights.idle * float(idle),
    }
