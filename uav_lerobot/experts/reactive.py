"""A reactive wanderer: flies forward and turns away from the nearer obstacle on the depth line.

It knows nothing but the current depth line, so it is a weak but honest scripted pilot for the
demo and for smoke tests; the frontier expert is the real scripted expert.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.experts.base import ScriptedPilot

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv


class ReactiveWanderer(ScriptedPilot):
    """Forward speed proportional to the free distance ahead; yaw towards the more open side."""

    kind = "reactive"

    def __init__(self, safe_distance: float = 1.0, turn_gain: float = 1.5) -> None:
        self.safe_distance = safe_distance
        self.turn_gain = turn_gain

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Action ``(forward, yaw_rate)`` from the env's centre depth line."""
        return self.act_on_depth_line(env.last_line_scan.depth)

    def act_on_depth_line(self, depth_line: np.ndarray) -> np.ndarray:
        """Action ``(forward, yaw_rate)`` for a 64-ray depth line (column 0 = leftmost)."""
        n = depth_line.shape[0]
        centre = depth_line[n // 2 - 8 : n // 2 + 8].min()
        left = depth_line[: n // 2].mean()
        right = depth_line[n // 2 :].mean()
        forward = float(np.clip((centre - self.safe_distance) / 2.0, 0.0, 1.0))
        # Positive yaw rate turns left (counter-clockwise).
        turn = self.turn_gain * (left - right) / max(left + right, 1e-6)
        if forward == 0.0:
            turn = 1.0 if left >= right else -1.0
        return np.array([forward, np.clip(turn, -1.0, 1.0)], dtype=np.float32)
