"""Benchmark the SAC learner of ``uav-finetune`` against the thesis-layout baseline, in one run.

    .venv/bin/python scripts/bench_sac.py                       # O4, batch 256, CPU
    .venv/bin/python scripts/bench_sac.py --json=bench_sac.json --device=cuda

Both sides update on the same transitions from the real env (train_1), batch 256, with
``uav-finetune``'s own sampling, encoding and :class:`~uav_lerobot.rl.sac.SACUpdater`:

- ``baseline``: the thesis's layout, ``--policy.encoder=convnext_gap --policy.flat_features=0
  --policy.shared_encoder=false`` (a ConvNeXt with global average pooling in the actor, the
  critics and the target critics: four encoder passes per update, two with backward; the 1-D
  inputs concatenated as they are);
- ``ours``: ``uav-finetune``'s default policy (``--policy.encoder=cnn``, the 1-D inputs
  projected to 64 values, the critics reading the actor's encoder: two passes, one with
  backward);
- ``frozen``: the same policy with ``--policy.freeze_encoder=true`` (updates on the encoder
  features stored in the replay buffer: the MLP heads alone).

The three alternate in rounds and each rate is the median over rounds, so a change of load on
the machine meets all of them. Collection (8 envs, this process + 1 worker, the policy sampling
actions) is timed first. The projection comes from ``uav-finetune``'s loop itself: ``ours``
takes ``--loop-steps`` env steps, each followed by the updates it owes at the default
update-to-data ratio, and 1M env steps take ``1M / that loop's env steps/s``. For comparison it
also prints the projection from the parts timed apart, ``1M / collection rate + 1M x ratio /
update rate``, which leaves out how env steps and updates share the cores.
``--json=FILE`` writes the figures for machines to read.
"""

from __future__ import annotations

import os

from uav_lerobot.rl.openmp import openmp_wait_environment

os.environ.update(openmp_wait_environment(os.environ))  # as uav-finetune, before torch

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from uav_lerobot.envs.vector import BatchedVectorEnv
from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.config import FinetuneConfig, resolve_device
from uav_lerobot.rl.frozen import encode_features, feature_batch, feature_space
from uav_lerobot.rl.policy import PolicyBundle, act, encode_transitions, new_policy
from uav_lerobot.rl.sac import SACHyperparameters, SACUpdater

SCENE = "train_1"
#: The thesis's layout, today's before the shared CNN encoder became the default.
BASELINE = {
    "encoder": "convnext_gap",
    "map_pool": 1,
    "flat_features": 0,
    "shared_encoder": False,
}


def collect(
    venv: BatchedVectorEnv,
    bundle: PolicyBundle | None,
    buffer: ReplayBuffer,
    steps: int,
    device: str,
) -> tuple[dict, float]:
    """Fill ``buffer`` with ``steps`` env steps from a reset (the policy's samples, or uniform
    random actions without a policy); the last observation and the env steps/s."""
    obs, _ = venv.reset(seed=0)
    buffer.start(obs)
    obs, seconds, _ = fly(venv, bundle, buffer, obs, steps, device)
    return obs, (steps // venv.num_envs) * venv.num_envs / seconds


def fly(
    venv: BatchedVectorEnv,
    bundle: PolicyBundle | None,
    buffer: ReplayBuffer,
    obs: dict,
    steps: int,
    device: str,
    learner: TimedLearner | None = None,
    updates_per_env_step: float = 0.0,
    batch_size: int = 256,
) -> tuple[dict, float, int]:
    """``steps`` env steps from ``obs`` as ``uav-finetune`` takes them: one action per env (the
    policy's sample, or uniform random without a policy), the transitions into ``buffer``,
    then the updates they owe ``learner`` at ``updates_per_env_step``. Returns the last
    observation, the seconds taken and the number of updates made."""
    n = venv.num_envs
    rng = np.random.default_rng(0)
    owed, updates = 0.0, 0
    start = time.perf_counter()
    for _ in range(steps // n):
        if bundle is None:
            actions = rng.uniform([0.0, -1.0], [1.0, 1.0], size=(n, 2)).astype(np.float32)
        else:
            actions = act(bundle, obs, stochastic=True, device=device)
        next_obs, rewards, terms, truncs, infos = venv.step(actions)
        done = terms | truncs
        finals = {int(e): infos["final_obs"][e] for e in np.flatnonzero(done)}
        buffer.add(actions, rewards, terms, truncs, next_obs, finals)
        obs = next_obs
        owed += n * updates_per_env_step
        while learner is not None and owed >= 1.0:
            learner.update(buffer, batch_size)
            owed -= 1.0
            updates += 1
    _synchronise(device)
    return obs, time.perf_counter() - start, updates


class TimedLearner:
    """One side of the comparison: a policy, its updater and the seconds of each round.
    ``frozen``: ``--policy.freeze_encoder=true``, updates on stored encoder features."""

    def __init__(
        self, name: str, network: dict, device: str, seed: int, frozen: bool = False
    ) -> None:
        torch.manual_seed(seed)
        self.name = name
        self.bundle = new_policy("O4", 0.2, critic_layer_norm=False, network=network, device=device)
        hp = SACHyperparameters(3e-4, 3e-4, 3e-4)
        self.updater = SACUpdater(self.bundle.policy, hp, freeze_encoder=frozen)
        self.frozen = frozen
        self.features: ReplayBuffer | None = None
        self.rng = np.random.default_rng(seed)
        self.device = device
        self.rates: list[float] = []

    def update(self, buffer: ReplayBuffer, batch_size: int) -> None:
        """One update as ``uav-finetune`` runs it: sample, encode (or read the stored
        features), SAC step."""
        if not self.frozen:
            batch = buffer.sample(batch_size, self.rng, self.device)
            self.updater.update(encode_transitions(self.bundle, batch))
            return
        if self.features is None:  # what a frozen-encoder run stores, once
            space = feature_space(self.bundle)
            self.features = buffer.map_observations(
                space, lambda o: encode_features(self.bundle, o, self.device)
            )
        batch = self.features.sample(batch_size, self.rng, self.device)
        self.updater.update(feature_batch(batch))

    def round(self, buffer: ReplayBuffer, batch_size: int, updates: int) -> None:
        """Time ``updates`` updates (synchronised with the device) and keep the rate."""
        _synchronise(self.device)
        start = time.perf_counter()
        for _ in range(updates):
            self.update(buffer, batch_size)
        _synchronise(self.device)
        self.rates.append(updates / (time.perf_counter() - start))

    @property
    def rate(self) -> float:
        """Median updates/s over the rounds."""
        return statistics.median(self.rates)


def _synchronise(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _fail(message: str) -> None:
    """Exit with status 2 and a one-line error."""
    print(f"bench_sac.py: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def device_name(device: str) -> str:
    """``cpu (x86_64, 2 cores)`` or the GPU's name."""
    if device.startswith("cuda"):
        return f"{device} ({torch.cuda.get_device_name(torch.device(device))})"
    model = platform.processor()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [line for line in cpuinfo.read_text().splitlines() if line.startswith("model name")]
        model = names[0].split(":", 1)[1].strip() if names else model
    return f"cpu ({model or platform.machine()}, {os.cpu_count()} cores)"


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark, print the figures and return them (the ``--json`` dict)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5, help="alternating rounds per side")
    p.add_argument("--updates", type=int, default=8, help="timed updates per round and side")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--collect-steps", type=int, default=4000)
    p.add_argument(
        "--loop-steps", type=int, default=4000, help="env steps of the timed training loop"
    )
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--device", default="cpu", help="torch device of the networks: cpu, cuda")
    p.add_argument("--json", dest="json_path", default=None, help="write the figures here")
    args = p.parse_args(argv)
    for name in (
        "rounds",
        "updates",
        "batch_size",
        "num_envs",
        "collect_steps",
        "loop_steps",
        "threads",
    ):
        if getattr(args, name) <= 0:
            _fail(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    try:
        device = resolve_device(args.device)
    except ValueError as e:
        _fail(str(e).replace("--policy.device", "--device"))
    torch.set_num_threads(args.threads)
    print(
        f"machine: {device_name(device)}, python {platform.python_version()}, torch "
        f"{torch.__version__}, {args.threads} torch threads"
    )

    utd = FinetuneConfig(from_scratch=True).updates_per_step
    venv = BatchedVectorEnv(args.num_envs, {"scene": SCENE, "observations": "O4"}, 1, 0.0005)
    capacity = 2 * (args.collect_steps + args.loop_steps)
    buffer = ReplayBuffer(capacity, venv.single_observation_space, 2, args.num_envs)
    ours = TimedLearner("ours", {}, device, seed=0)
    try:
        obs, env_rate = collect(venv, ours.bundle, buffer, args.collect_steps, device)
        print(
            f"collection ({args.num_envs} envs, this process + 1 worker, policy sampling): "
            f"{env_rate:.0f} env steps/s"
        )
        baseline = TimedLearner("baseline", BASELINE, device, seed=0)
        frozen = TimedLearner("frozen", {}, device, seed=0, frozen=True)
        sides = (baseline, ours, frozen)
        for side in sides:  # warm-up: allocator, kernels
            for _ in range(3):
                side.update(buffer, args.batch_size)
        for _ in range(args.rounds):
            for side in sides:
                side.round(buffer, args.batch_size, args.updates)
        # uav-finetune's loop itself: env steps interleaved with the updates they owe.
        loop_steps = (args.loop_steps // args.num_envs) * args.num_envs
        _, loop_s, loop_updates = fly(
            venv, ours.bundle, buffer, obs, loop_steps, device, ours, utd, args.batch_size
        )
    finally:
        venv.close()
    speedup = ours.rate / baseline.rate
    print(
        f"updates at batch {args.batch_size} (median of {args.rounds} rounds of "
        f"{args.updates}): ours {ours.rate:.2f}/s ({1e3 / ours.rate:.1f} ms), baseline "
        f"(convnext_gap, own critic encoders) {baseline.rate:.2f}/s "
        f"({1e3 / baseline.rate:.1f} ms) = {speedup:.2f}x (target >= 10x)"
    )
    print(
        f"  with --policy.freeze_encoder=true (MLP heads on stored features): "
        f"{frozen.rate:.2f}/s ({1e3 / frozen.rate:.1f} ms) = {frozen.rate / baseline.rate:.1f}x"
    )
    loop_rate = loop_steps / loop_s
    hours = 1e6 / loop_rate / 3600
    # Seconds per update inside the loop, beyond what the env steps cost on their own.
    update_s = max(loop_s - loop_steps / env_rate, 1e-9) / max(loop_updates, 1)
    fit = max((3 * 3600 - 1e6 / env_rate) / update_s / 1e6, 0.0)
    print(
        f"uav-finetune's loop ({loop_steps} env steps, {loop_updates} updates at "
        f"updates_per_step={utd:g}): {loop_rate:.0f} env steps/s, {1e3 * update_s:.1f} ms per "
        f"update in the loop; 1M env steps ({int(1e6 * utd)} updates): {hours:.2f} h projected "
        f"(target <= 3 h); the largest ratio that fits 3 h: {fit:.3f}"
    )
    parts_hours = (1e6 / env_rate + 1e6 * utd / ours.rate) / 3600
    print(
        f"  from the parts timed apart (1M / collection rate + {int(1e6 * utd)} / update rate): "
        f"{parts_hours:.2f} h"
    )
    figures = {
        "updates_per_s": ours.rate,
        "baseline_updates_per_s": baseline.rate,
        "speedup": speedup,
        "batch_size": args.batch_size,
        "updates_per_env_step": utd,
        "hours_per_1M_env_steps": hours,
        "env_steps_per_s": env_rate,
        "loop_env_steps_per_s": loop_rate,
        "parts_hours_per_1M_env_steps": parts_hours,
        "frozen_encoder_updates_per_s": frozen.rate,
        "device": device_name(device),
    }
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json_path}")
    return figures


if __name__ == "__main__":
    main()
