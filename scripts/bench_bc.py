"""Benchmark ``uav_bc`` training on this machine: BC updates per second on a synthetic batch, and
the data-loading cost of a real ``LeRobotDataset`` ``DataLoader``.

The thesis's recipe is 2000 iterations at batch 200 (target here: <= 10 minutes on a laptop
CPU). The update is measured exactly as ``lerobot-train`` runs it (preprocessor on a batch in the
dataset's encoding, forward, backward, gradient clipping, Adam step); data loading separately
(``lerobot-train`` loads the next batch in the main process with ``--num_workers=0``, or in
parallel with workers).

    .venv/bin/python scripts/bench_bc.py                          # O4, 2000 iterations
    .venv/bin/python scripts/bench_bc.py --iterations=200 --observations=O5
    .venv/bin/python scripts/bench_bc.py --dataset-root=/path/to/ds --repo-id=local/uav_expert

Without ``--dataset-root`` the data-loading part writes a synthetic dataset (random env-like
observations through the recorder's own ``frame_from_step``) to a temporary directory.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot.configs import FeatureType
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.observations import dataset_input_features
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

from uav_lerobot.data.features import dataset_features, frame_from_step

VELOCITY_KEYS = ("observation.linear_velocity", "observation.angular_velocity")


def parse_args() -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--observations", default="O4", help="observation set O1..O6 (default O4)")
    p.add_argument("--batch-size", type=int, default=200)
    p.add_argument("--iterations", type=int, default=2000, help="timed BC updates")
    p.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    p.add_argument("--dataset-root", type=Path, default=None, help="a LeRobotDataset directory")
    p.add_argument("--repo-id", default="local/bench_bc", help="its repo id")
    p.add_argument("--synthetic-frames", type=int, default=1000, help="frames if no dataset")
    p.add_argument("--num-workers", type=int, nargs="+", default=[0, 2])
    p.add_argument("--data-batches", type=int, default=10, help="timed batches per setting")
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    return p.parse_args()


def make_policy(observations: str) -> UAVBCPolicy:
    """A fresh ``uav_bc`` policy with the features ``lerobot-train`` derives from a dataset."""
    features = dataset_input_features()
    config = UAVBCConfig(
        observations=observations,
        device="cpu",
        input_features={k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
        output_features={k: v for k, v in features.items() if v.type is FeatureType.ACTION},
    )
    return UAVBCPolicy(config)


def random_env_observation(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Random observations with the env's keys, shapes and value ranges."""
    return {
        "occupancy": rng.integers(0, 4, (64, 64), dtype=np.uint8),
        "semantic": rng.integers(0, 6, (48, 64), dtype=np.uint8),
        "depth": rng.uniform(0, 4, (48, 64)).astype(np.float32),
        "depth_line": rng.uniform(0, 4, 64).astype(np.float32),
        "semantic_line": rng.integers(0, 6, 64, dtype=np.uint8),
        "linear_velocity": rng.normal(0, 0.5, 3).astype(np.float32),
        "angular_velocity": rng.normal(0, 0.5, 3).astype(np.float32),
    }


def synthetic_batch(batch_size: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch in the dataset's encoding (palette images float (B, 3, H, W) in [0, 1])."""
    rng = np.random.default_rng(seed)
    info = {"pose": np.zeros(4, np.float32), "coverage": 0.0}
    frames = [
        frame_from_step(
            random_env_observation(rng), rng.uniform((0, -1), (1, 1)), 0.0, False, False, info
        )
        for _ in range(batch_size)
    ]

    def stack(key: str) -> torch.Tensor:
        values = torch.from_numpy(np.stack([f[key] for f in frames]))
        if values.dim() == 4:  # (B, H, W, 3) uint8 -> LeRobot's float (B, 3, H, W)
            return values.permute(0, 3, 1, 2).float() / 255.0
        return values.float()

    keys = [
        "observation.occupancy",
        "observation.images.semantic",
        "observation.depth_line",
        "observation.semantic_line",
        *VELOCITY_KEYS,
        "action",
    ]
    return {k: stack(k) for k in keys}


def velocity_stats() -> dict[str, dict[str, torch.Tensor]]:
    """Unit stats for the velocity sets (their values do not change the cost)."""
    return {k: {"mean": torch.zeros(3), "std": torch.ones(3)} for k in VELOCITY_KEYS}


def bench_updates(observations: str, batch_size: int, iterations: int) -> dict[str, float]:
    """Time ``iterations`` BC updates as lerobot-train runs them, on one synthetic batch."""
    torch.manual_seed(0)
    policy = make_policy(observations)
    pre, _ = make_uav_bc_pre_post_processors(policy.config, velocity_stats())
    preset = policy.config.get_optimizer_preset()
    optimizer = preset.build(policy.get_optim_params())
    raw = synthetic_batch(batch_size)
    policy.train()

    def update() -> tuple[float, float]:
        start = time.perf_counter()
        batch = pre(dict(raw))
        prep = time.perf_counter() - start
        loss, _ = policy.forward(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), preset.grad_clip_norm)
        optimizer.step()
        optimizer.zero_grad()
        return prep, time.perf_counter() - start

    for _ in range(5):  # warm-up (allocator, oneDNN primitives)
        update()
    start, cpu_start = time.perf_counter(), time.process_time()
    prep_total = sum(update()[0] for _ in range(iterations))
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    per_iter = wall / iterations
    return {
        "iterations": iterations,
        "wall_s": wall,
        "ms_per_iteration": 1000 * per_iter,
        "cpu_ms_per_iteration": 1000 * cpu / iterations,
        "preprocess_ms_per_iteration": 1000 * prep_total / iterations,
        "samples_per_s": batch_size / per_iter,
        "wall_2000_iterations_s": 2000 * per_iter,
        "parameters": sum(p.numel() for p in policy.parameters()),
        "encoder_parameters": sum(p.numel() for p in policy.actor.encoder.parameters()),
    }


def write_synthetic_dataset(root: Path, repo_id: str, frames: int) -> None:
    """A finalized dataset of ``frames`` random frames in uav-record's exact schema."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create(
        repo_id, fps=4, features=dataset_features(), root=root, use_videos=False
    )
    rng = np.random.default_rng(1)
    info = {"pose": np.zeros(4, np.float32), "coverage": 0.0}
    per_episode = 200
    for start in range(0, frames, per_episode):
        for _ in range(min(per_episode, frames - start)):
            action = rng.uniform((0, -1), (1, 1))
            frame = frame_from_step(random_env_observation(rng), action, 0.0, False, False, info)
            ds.add_frame({**frame, "task": "explore"})
        ds.save_episode()
    ds.finalize()


def _cycle(loader: Any) -> Iterator[Any]:
    while True:
        yield from loader


def bench_loading(
    root: Path, repo_id: str, batch_size: int, workers: list[int], batches: int
) -> list[dict[str, float]]:
    """Seconds per batch of a shuffled ``DataLoader`` over the dataset, per worker count."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    results = []
    for n in workers:
        loader = torch.utils.data.DataLoader(
            dataset,
            batch_size=batch_size,
            shuffle=True,
            num_workers=n,
            drop_last=True,
            persistent_workers=n > 0,
            multiprocessing_context="spawn" if n > 0 else None,
        )
        it = _cycle(loader)
        next(it)  # start the workers
        start = time.perf_counter()
        for _ in range(batches):
            next(it)
        per_batch = (time.perf_counter() - start) / batches
        results.append(
            {"num_workers": n, "ms_per_batch": 1000 * per_batch, "frames": dataset.num_frames}
        )
        del it, loader
    return results


def main() -> None:
    """Run both benchmarks and print a summary (and JSON with ``--json``)."""
    args = parse_args()
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()[0]
    updates = bench_updates(args.observations, args.batch_size, args.iterations)
    with tempfile.TemporaryDirectory(prefix="bench_bc_") as tmp:
        root = args.dataset_root
        if root is None:
            root = Path(tmp) / "ds"
            write_synthetic_dataset(root, args.repo_id, args.synthetic_frames)
        loading = bench_loading(
            root, args.repo_id, args.batch_size, args.num_workers, args.data_batches
        )
    load = (load_before, os.getloadavg()[0])
    update_ms = updates["ms_per_iteration"]
    serial = next((r for r in loading if r["num_workers"] == 0), loading[0])
    estimate = 2000 * (update_ms + serial["ms_per_batch"]) / 1000
    results = {
        "observations": args.observations,
        "batch_size": args.batch_size,
        "threads": args.threads,
        "cpus": os.cpu_count(),
        "load_average_1min": load,
        "updates": updates,
        "loading": loading,
        "estimated_lerobot_train_2000_s_num_workers_0": estimate,
    }
    print(
        f"uav_bc {args.observations}, batch {args.batch_size}, {args.threads} torch threads, "
        f"{updates['parameters']:,} parameters ({updates['encoder_parameters']:,} encoder); "
        f"{os.cpu_count()} CPUs, 1-min load average {load[0]:.1f} -> {load[1]:.1f}"
    )
    print(
        f"  BC update (synthetic batch): {update_ms:.1f} ms/iteration "
        f"(preprocess {updates['preprocess_ms_per_iteration']:.1f} ms; process CPU time "
        f"{updates['cpu_ms_per_iteration']:.1f} ms), {updates['samples_per_s']:.0f} samples/s"
    )
    print(
        f"  {updates['iterations']} iterations took {updates['wall_s']:.1f} s; "
        f"2000 iterations: {updates['wall_2000_iterations_s'] / 60:.2f} min"
    )
    for r in loading:
        print(
            f"  DataLoader num_workers={r['num_workers']}: {r['ms_per_batch']:.1f} ms/batch "
            f"({r['frames']} frames)"
        )
    print(f"  lerobot-train estimate, 2000 iterations, num_workers=0: {estimate / 60:.2f} min")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
