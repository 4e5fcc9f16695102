"""A fingerprint of the env's behaviour: one SHA-256 over seeded episodes.

Usage: ``python scripts/fingerprint_env.py [--observations O6] [--steps 400]``. Runs 3 seeded
episodes on each of ``--scenes`` with seeded random actions and hashes every observation,
reward and coverage. Two commits that print the same digest produce the same episodes, bit for
bit, so a speed change can be checked against the code before it::

    git worktree add /tmp/before HEAD~1
    PYTHONPATH=/tmp/before python scripts/fingerprint_env.py
    python scripts/fingerprint_env.py
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv


def fingerprint(scenes: list[str], observations: str, episodes: int, steps: int) -> str:
    """Hex SHA-256 of ``episodes`` seeded episodes (at most ``steps`` steps) on each scene."""
    digest = hashlib.sha256()
    for scene in scenes:
        env = ExploreEnv(scene=scene, observations=observations)
        for episode in range(episodes):
            env.reset(seed=episode)
            rng = np.random.default_rng(episode)
            for _ in range(steps):
                action = np.array([rng.uniform() ** 0.3, rng.uniform(-1, 1)], dtype=np.float32)
                obs, reward, terminated, truncated, info = env.step(action)
                for key in sorted(obs):
                    digest.update(np.ascontiguousarray(obs[key]).tobytes())
                digest.update(np.float64(reward).tobytes())
                digest.update(np.float64(info["coverage"]).tobytes())
                if terminated or truncated:
                    break
        env.close()
    return digest.hexdigest()


def main() -> None:
    """Print the fingerprint."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="train_1,test_A,test_C,gen:7")
    parser.add_argument("--observations", default="O6")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    scenes = args.scenes.split(",")
    print(fingerprint(scenes, args.observations, args.episodes, args.steps))


if __name__ == "__main__":
    main()
