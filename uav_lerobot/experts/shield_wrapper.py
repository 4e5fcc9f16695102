"""The footprint shield as a gymnasium wrapper: every action an env is given, filtered.

``ShieldWrapper(ExploreEnv(...), ShieldConfig(margin=0.1))`` clips each action to the action
box, runs it through a :class:`~uav_lerobot.experts.shield.FootprintShield` on the drone's own
map and flies what the shield lets through. ``info`` gains ``executed_action`` (what flew),
``shield_intervened`` (whether the shield changed the action) and ``reward_shield``; the reward
gains that term, ``-penalty x |a - a_shield|_1``, so that a policy trained through the shield
pays for leaning on it (``uav-finetune --env.shield_weight``; 0 elsewhere). Every CLI that
flies a policy applies it the same way from its ``--shield.*`` section (docs/shield.md).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import gymnasium as gym
import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.frontier import sensors
from uav_lerobot.experts.shield import FootprintShield, ShieldConfig

Observation = dict[str, np.ndarray]
#: Reward per unit of L1 change of a training env's shield (``uav-finetune --env.shield_weight``):
#: without it the shield makes pushing into a wall free, and a fine-tuned actor learns to do it.
SHIELD_PENALTY = 0.5


class ShieldWrapper(gym.Wrapper[Observation, np.ndarray, Observation, np.ndarray]):
    """An :class:`ExploreEnv` whose actions pass the footprint shield (module docstring).

    Args:
        env: the env (an :class:`ExploreEnv`, possibly wrapped).
        config: the shield's settings; ``config.margin`` must be set.
        penalty: reward per unit of L1 change the shield made to the action (>= 0).
    """

    def __init__(self, env: gym.Env, config: ShieldConfig, penalty: float = 0.0) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, ExploreEnv):
            raise TypeError(f"ShieldWrapper needs an ExploreEnv, got {type(env.unwrapped)}")
        if not penalty >= 0:
            raise ValueError(f"the shield's penalty must be >= 0, got {penalty}")
        self.shield = FootprintShield(config)
        self.penalty = float(penalty)

    @property
    def config(self) -> ShieldConfig:
        """The shield's settings."""
        return self.shield.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Reset the env and forget the shield's escape turn in progress."""
        self.shield.reset()
        return self.env.reset(seed=seed, options=options)

    def reset_in_stages(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> Generator[None, None, tuple[Observation, dict[str, Any]]]:
        """:meth:`ExploreEnv.reset_in_stages` with the shield reset first (the batched vector
        env's spare resets)."""
        self.shield.reset()
        return (yield from self.env.unwrapped.reset_in_stages(seed=seed, options=options))

    def step(self, action: np.ndarray) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Clip ``action`` to the box, filter it, fly the result and charge the change."""
        forward = min(max(float(action[0]), 0.0), 1.0)
        yaw_rate = min(max(float(action[1]), -1.0), 1.0)
        wanted = np.array([forward, yaw_rate], np.float32)
        executed = self.shield.filter(sensors(self.env.unwrapped), wanted)
        change = float(np.abs(wanted - executed).sum())
        obs, _, terminated, truncated, info = self.env.step(executed)
        term = -self.penalty * change
        # The env's reward is the sum of its ``reward_*`` terms: summed again with this one
        # (Python's compensated float sum), the reward is the same whichever way it is split.
        reward = float(sum([*(v for k, v in info.items() if k.startswith("reward_")), term]))
        info = info | {
            "reward_shield": term,
            "executed_action": executed,
            "shield_intervened": change > 0.0,
        }
        return obs, reward, terminated, truncated, info


def shielded(env: gym.Env, config: ShieldConfig, penalty: float = 0.0) -> gym.Env:
    """``env`` through a :class:`ShieldWrapper` when ``config`` turns the shield on, else
    ``env`` itself."""
    return ShieldWrapper(env, config, penalty) if config.on else env
