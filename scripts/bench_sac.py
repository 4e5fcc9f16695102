"""Benchmark SAC fine-tuning on this machine: env steps/s while collecting, gradient updates/s,
and Stable-Baselines3's SAC updates/s with the same networks and batch, as a ratio.

    .venv/bin/python scripts/bench_sac.py                 # O4, batch 256, 30 timed updates each
    .venv/bin/python scripts/bench_sac.py --updates 60 --num-envs 8

Both sides train the thesis's networks (the ``uav_bc`` actor: ConvNeXt map encoder to 128
features + depth line + one-hot semantic line, MLP 256-128, tanh-Gaussian head; twin critics
MLP 256-128 over their own encoder of the same design) at batch 256 on 2 torch threads, on
transitions from the real env; SB3's features extractor one-hots the class ids inside the
network as ``uav-finetune``'s preprocessor does. SB3 runs with its defaults otherwise
(``share_features_extractor=False``: actor and critics have their own encoders, like ours).
Then it projects the wall time of 1M env steps at ``uav-finetune``'s default update-to-data
ratio, and the largest ratio that fits 3 hours.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as uav-finetune runs

import argparse
import platform
import time

import numpy as np
import torch

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.vector import BatchedVectorEnv
from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.config import FinetuneConfig
from uav_lerobot.rl.finetune import _canonical
from uav_lerobot.rl.policy import act, new_policy
from uav_lerobot.rl.sac import SACHyperparameters, SACUpdater

SCENE = "train_1"


def collect(venv: BatchedVectorEnv, bundle, buffer: ReplayBuffer, steps: int) -> float:
    """Fill ``buffer`` with ``steps`` env steps of the policy's samples; env steps/s."""
    obs, _ = venv.reset(seed=0)
    buffer.start(obs)
    n = venv.num_envs
    start = time.perf_counter()
    for _ in range(steps // n):
        actions = act(bundle, obs, stochastic=True)
        next_obs, rewards, terms, truncs, infos = venv.step(actions)
        done = terms | truncs
        finals = {int(e): infos["final_obs"][e] for e in np.flatnonzero(done)}
        buffer.add(actions, rewards, terms, truncs, next_obs, finals)
        obs = next_obs
    return (steps // n) * n / (time.perf_counter() - start)


def ours_updates_per_s(bundle, buffer: ReplayBuffer, batch_size: int, updates: int) -> float:
    """uav-finetune's update (sample, encode, SAC step) per second."""
    updater = SACUpdater(bundle.policy, SACHyperparameters())
    rng = np.random.default_rng(0)
    cfg = FinetuneConfig(from_scratch=True, batch_size=batch_size)

    def one() -> None:
        updater.update(_canonical(bundle, buffer.sample(cfg.batch_size, rng)))

    for _ in range(3):
        one()
    start = time.perf_counter()
    for _ in range(updates):
        one()
    return updates / (time.perf_counter() - start)


def sb3_updates_per_s(buffer: ReplayBuffer, batch_size: int, updates: int) -> float:
    """SB3 SAC ``train()`` gradient steps per second with the same networks."""
    import gymnasium as gym
    from lerobot_policy_uav.networks import ConvNeXtEncoder, UAVNetworkSpec
    from stable_baselines3 import SAC
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    spec = UAVNetworkSpec()

    class UAVFeatures(BaseFeaturesExtractor):
        """The uav_bc encoder for SB3: one-hot map -> ConvNeXt -> 128, + depth/4 + one-hot line."""

        def __init__(self, observation_space: gym.spaces.Dict) -> None:
            super().__init__(observation_space, features_dim=spec.feature_dim + 64 + 6 * 64)
            self.map = ConvNeXtEncoder(
                4, spec.feature_dim, spec.encoder_dims, spec.encoder_depths, spec.stem_stride
            )

        def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
            occupancy = torch.nn.functional.one_hot(obs["occupancy"].long(), 4)
            line = torch.nn.functional.one_hot(obs["semantic_line"].long(), 6)
            return torch.cat(
                [
                    self.map(occupancy.permute(0, 3, 1, 2).float()),
                    obs["depth_line"] / 4.0,
                    line.permute(0, 2, 1).flatten(1).float(),
                ],
                dim=1,
            )

    env = ExploreEnv(scene=SCENE, observations="O4")
    model = SAC(
        "MultiInputPolicy",
        env,
        batch_size=batch_size,
        buffer_size=buffer.rows + 10,
        learning_starts=0,
        policy_kwargs={"features_extractor_class": UAVFeatures, "net_arch": [256, 128]},
        device="cpu",
        seed=0,
    )
    rows = np.flatnonzero(buffer.is_start[: buffer.rows])
    for row in rows:  # the same transitions as ours, through SB3's own buffer
        nxt = buffer.next_row[row]
        model.replay_buffer.add(
            {k: v[row][None] for k, v in buffer.obs.items()},
            {k: v[nxt][None] for k, v in buffer.obs.items()},
            buffer.action[row][None],
            buffer.reward[row][None],
            np.array([buffer.terminated[row]]),
            [{}],
        )
    model._logger = _quiet_logger()
    model.train(gradient_steps=3, batch_size=batch_size)
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=batch_size)
    return updates / (time.perf_counter() - start)


def _quiet_logger():
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


def main() -> None:
    """Run the benchmark and print the figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=30, help="timed updates per implementation")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--collect-steps", type=int, default=4000)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}, torch {torch.__version__}, {args.threads} torch threads"
    )

    bundle = new_policy("O4", 0.01, critic_layer_norm=False, network={})
    venv = BatchedVectorEnv(args.num_envs, {"scene": SCENE, "observations": "O4"}, 1, 0.0005)
    buffer = ReplayBuffer(args.collect_steps * 2, venv.single_observation_space, 2, args.num_envs)
    env_rate = collect(venv, bundle, buffer, args.collect_steps)
    venv.close()
    print(
        f"collection ({args.num_envs} envs, this process + 1 worker, policy sampling): "
        f"{env_rate:.0f} env steps/s"
    )

    ours = ours_updates_per_s(bundle, buffer, args.batch_size, args.updates)
    sb3 = sb3_updates_per_s(buffer, args.batch_size, args.updates)
    print(
        f"updates at batch {args.batch_size}: uav-finetune {ours:.2f}/s, "
        f"SB3 SAC {sb3:.2f}/s = {ours / sb3:.2f}x SB3 (target >= 1.5x)"
    )

    utd = FinetuneConfig(from_scratch=True).updates_per_step
    hours = (1e6 / env_rate + 1e6 * utd / ours) / 3600
    fit = max((3 * 3600 - 1e6 / env_rate) * ours / 1e6, 0.0)
    print(
        f"1M env steps at updates_per_step={utd:g} ({int(1e6 * utd)} updates): "
        f"{hours:.1f} h projected (target <= 3 h); the largest ratio that fits 3 h: {fit:.3f}"
    )


if __name__ == "__main__":
    main()
