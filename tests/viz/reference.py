"""The reference flight of the viz tests: the env driven directly, what the viewer should show."""

from __future__ import annotations

import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.viz.rollout import make_pilot


def fly(pilot_name: str, seconds: float, seed: int = 0) -> dict[str, list]:
    """Observations, infos and world grids of every state, and the actions, of a flight on
    ``tiny`` (the same env settings and seeds as ``uav-viz`` and the recorder use)."""
    env = ExploreEnv(scene="tiny", observations="all", time_limit_s=seconds, seed=seed)
    pilot = make_pilot(pilot_name, seed=seed)
    obs, info = env.reset(seed=seed)
    pilot.reset(env)
    out: dict[str, list] = {"obs": [obs], "info": [info], "grid": [], "action": []}
    done = False
    while True:
        out["grid"].append(env.runtime.grid.states.copy())
        if done:
            return out
        action = np.asarray(pilot.act(env, obs))
        obs, _, terminated, truncated, info = env.step(action)
        out["obs"].append(obs)
        out["info"].append(info)
        out["action"].append(action)
        done = terminated or truncated
