"""Periodic evaluation during training: the deterministic policy from fixed starts of a scene."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.envs.vector import Wrapper, make_env
from uav_lerobot.rl.policy import PolicyBundle, act
from uav_lerobot.scenes.catalog import scene_info, scene_list
from uav_lerobot.scenes.spawns import evaluation_start_indices
from uav_lerobot.sim.spec import DroneSpec


@dataclass(frozen=True)
class EvaluationResult:
    """Means over the episodes of one evaluation."""

    episodes: int
    coverage: float
    success_rate: float
    collision_rate: float
    time_s: float
    return_: float

    def ranking(self) -> tuple[float, float, float]:
        """The order of checkpoint selection, larger is better: most successes, then fewest
        collisions, then most coverage."""
        return (self.success_rate, -self.collision_rate, self.coverage)

    def row(self, env_steps: int) -> dict[str, float]:
        """A row of ``evaluations.csv``."""
        return {
            "env_steps": env_steps,
            "episodes": self.episodes,
            "coverage": self.coverage,
            "success_rate": self.success_rate,
            "collision_rate": self.collision_rate,
            "time_s": self.time_s,
            "return": self.return_,
        }


def evaluate(
    bundle: PolicyBundle,
    scene: str,
    starts: int,
    time_limit_s: float = TIME_LIMIT_S,
    controller: str = "ideal",
    wrappers: Sequence[Wrapper] = (),
    hull: str = "box",
) -> EvaluationResult:
    """Fly the deterministic policy from ``starts`` evaluation starts of each of the
    comma-separated scenes ``scene`` (the evenly spread ones ``uav-eval --starts`` flies), all
    episodes stepped together (one batched forward pass per step); the result averages every
    episode. ``controller``, ``wrappers`` (the footprint shield with its reward weight) and
    ``hull`` (the drone's collision hull) are the training envs' own, so the evaluation flies
    the env the policy learns in."""
    scenes = scene_list(scene)
    if not scenes:
        raise ValueError(f"no evaluation scene in {scene!r}")
    picked = [
        (name, i)
        for name in scenes
        for i in evaluation_start_indices(scene_info(name).n_evaluation_starts, starts)
    ]
    envs = [
        make_env(
            {
                "scene": name,
                "observations": bundle.observations,
                "controller": controller,
                "drone": DroneSpec(hull=hull),
                "spawn": i,
                "time_limit_s": time_limit_s,
            },
            wrappers,
        )
        for name, i in picked
    ]
    seeds = [i for _, i in picked]
    observations = [env.reset(seed=seed)[0] for seed, env in zip(seeds, envs, strict=True)]
    returns = np.zeros(len(envs))
    final: list[dict | None] = [None] * len(envs)
    running = list(range(len(envs)))
    while running:
        batch = {key: np.stack([observations[i][key] for i in running]) for key in observations[0]}
        actions = act(bundle, batch, stochastic=False)
        still = []
        for action, i in zip(actions, running, strict=True):
            obs, reward, terminated, truncated, info = envs[i].step(action)
            returns[i] += reward
            observations[i] = obs
            if terminated or truncated:
                final[i] = info
            else:
                still.append(i)
        running = still
    for env in envs:
        env.close()
    infos = [f for f in final if f is not None]
    return EvaluationResult(
        episodes=len(envs),
        coverage=float(np.mean([f["coverage"] for f in infos])),
        success_rate=float(np.mean([f["is_success"] for f in infos])),
        collision_rate=float(np.mean([f["collided"] for f in infos])),
        time_s=float(np.mean([f["time_s"] for f in infos])),
        return_=float(returns.mean()),
    )
