"""A uav_bc checkpoint trained by the real lerobot-train flies in uav-eval's checkpoint pilot."""

from __future__ import annotations

import numpy as np
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot


@pytest.mark.slow
def test_uav_eval_flies_a_trained_uav_bc_checkpoint(trained_uav_bc_checkpoint) -> None:
    pilot = load_checkpoint_pilot(trained_uav_bc_checkpoint)
    env = ExploreEnv(scene="tiny", observations="O4", spawn=0)
    obs, _ = env.reset(seed=0)
    pilot.reset(env)
    actions = []
    for _ in range(5):
        action = np.asarray(pilot.act(env, obs))
        assert action.shape == (2,) and 0.0 <= action[0] <= 1.0 and -1.0 <= action[1] <= 1.0
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    # Deterministic: a fresh pilot from the same checkpoint repeats the first action exactly.
    again = load_checkpoint_pilot(trained_uav_bc_checkpoint)
    first_obs, _ = ExploreEnv(scene="tiny", observations="O4", spawn=0).reset(seed=0)
    np.testing.assert_array_equal(np.asarray(again.act(env, first_obs)), actions[0])
