"""Potential-based reward shaping towards the nearest frontier, as a gymnasium wrapper.

``FrontierShapingWrapper(ExploreEnv(...), weight=1.0, gamma=0.99)`` adds
``gamma * phi(s') - phi(s)`` to every reward, with the potential ``phi(s) = -weight * L(s)`` and
``L`` the length (m) of the frontier guide's path from the drone to the nearest frontier on its
own map (:mod:`uav_lerobot.mapping.frontier_guide`, capped at its 15 m scale; no reachable
frontier reads 15 m). ``phi`` of a terminal state is 0. Such a term (Ng, Harada and Russell
1999) leaves the optimal policies of the env unchanged: along any episode its discounted sum
telescopes to ``-phi(s_0)`` (plus ``gamma^T phi(s_T)`` when the time limit cuts it), so it only
tells the learner earlier which way the next cells lie. Where every cell around the drone is
already mapped the thesis's reward (0.1 per new cell) is silent; this term is not.

``info`` gains ``reward_frontier_shaping`` (the term) and ``frontier_distance_m`` (``L(s')``);
the reward is the sum of the ``reward_*`` terms, as the env's own is. ``uav-finetune
--env.frontier_shaping=WEIGHT`` puts it on the training envs only; evaluations see the
thesis's reward.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import gymnasium as gym
import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.observations import FRONTIER_GUIDE

Observation = dict[str, np.ndarray]


class FrontierShapingWrapper(gym.Wrapper[Observation, np.ndarray, Observation, np.ndarray]):
    """An :class:`ExploreEnv` whose reward gains the frontier potential's difference.

    Args:
        env: the env (an :class:`ExploreEnv`, possibly wrapped, e.g. by the shield).
        weight: reward per metre the drone's path to the nearest frontier shortens (> 0).
        gamma: the learner's discount, which the term must use to leave the optimal policies
            unchanged (in (0, 1]).
    """

    def __init__(self, env: gym.Env, weight: float, gamma: float) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, ExploreEnv):
            raise TypeError(
                f"FrontierShapingWrapper needs an ExploreEnv, got {type(env.unwrapped)}"
            )
        if not weight > 0:
            raise ValueError(f"the shaping weight must be > 0, got {weight}")
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        self.weight = float(weight)
        self.gamma = float(gamma)
        self._distance = 0.0  # L(s) of the current state

    def frontier_distance(self, obs: Observation) -> float:
        """``L(s)`` (m) of the state the env is in: read off the observation's frontier guide
        when it has one, else computed the same way on the drone's map."""
        explore: ExploreEnv = self.env.unwrapped
        rt = explore.runtime
        guide = obs.get(FRONTIER_GUIDE)
        if guide is None:
            x, y, _, yaw = rt.world.pose
            guide = rt.guide(rt.grid.states, x, y, yaw)
        return float(guide[2]) * rt.guide.distance_scale

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Reset the env and take the start's distance to the nearest frontier."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._distance = self.frontier_distance(obs)
        return obs, info

    def reset_in_stages(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> Generator[None, None, tuple[Observation, dict[str, Any]]]:
        """The inner env's staged reset (the batched vector env's spare resets), then the
        start's distance."""
        inner = self.env if hasattr(self.env, "reset_in_stages") else self.env.unwrapped
        obs, info = yield from inner.reset_in_stages(seed=seed, options=options)
        self._distance = self.frontier_distance(obs)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Step the env and add ``gamma * phi(s') - phi(s)`` (``phi(s') = 0`` if terminated)."""
        obs, _, terminated, truncated, info = self.env.step(action)
        distance = self.frontier_distance(obs)
        potential_next = 0.0 if terminated else -self.weight * distance
        term = self.gamma * potential_next + self.weight * self._distance
        self._distance = distance
        # The reward is the sum of the ``reward_*`` terms (as the env's and the shield's are).
        reward = float(sum([*(v for k, v in info.items() if k.startswith("reward_")), term]))
        info = info | {"reward_frontier_shaping": term, "frontier_distance_m": distance}
        return obs, reward, terminated, truncated, info
