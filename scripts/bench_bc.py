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

``--slim-copy`` also times the loader on a copy of the dataset without the image features the
observation set does not read (made by LeRobot's own ``lerobot-edit-dataset --operation.type=
remove_feature``: for O4 the depth and semantic images, two of the three images decoded per
frame). ``--train-steps=N`` runs the real ``lerobot-train`` CLI for N steps on the dataset (and
on the slim copy with ``--slim-copy``) with the documented flags and reports its wall time, its
CPU time (user + sys of the process and its DataLoader workers) and the 1-minute load average:

    .venv/bin/python scripts/bench_bc.py --dataset-root=DIR --iterations=200 --slim-copy \\
        --train-steps=2000 --train-workers=2 --train-threads=1 --json=bench.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.observations import dataset_policy_features, input_feature_keys
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

from uav_lerobot.data.features import dataset_features, frame_from_step

VELOCITY_KEYS = ("observation.linear_velocity", "observation.angular_velocity")
BIN = Path(sys.executable).parent
#: A step line of ``lerobot-train``'s log (``step:100 ... loss:0.123 ... updt_s:0.08 data_s:0.1``).
STEP_RE = re.compile(r"step:(\d+\S*) .*?loss:([0-9.]+).*?updt_s:([0-9.]+) data_s:([0-9.]+)")


def parse_args() -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--observations", default="O4", help="observation set O1..O8 (default O4)")
    p.add_argument("--batch-size", type=int, default=200)
    p.add_argument("--iterations", type=int, default=2000, help="timed BC updates")
    p.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    p.add_argument("--dataset-root", type=Path, default=None, help="a LeRobotDataset directory")
    p.add_argument("--repo-id", default="local/bench_bc", help="its repo id")
    p.add_argument("--synthetic-frames", type=int, default=1000, help="frames if no dataset")
    p.add_argument("--num-workers", type=int, nargs="+", default=[0, 2])
    p.add_argument("--data-batches", type=int, default=10, help="timed batches per setting")
    p.add_argument(
        "--slim-copy",
        action="store_true",
        help="also time a copy without the image features the set does not read",
    )
    p.add_argument(
        "--slim-root",
        type=Path,
        default=None,
        help="where the slim copy goes (kept); default: a temporary directory (deleted)",
    )
    p.add_argument(
        "--train-steps",
        type=int,
        default=0,
        help="also run the real lerobot-train for this many steps (0: skip)",
    )
    p.add_argument("--train-workers", type=int, default=2, help="lerobot-train --num_workers")
    p.add_argument(
        "--train-threads",
        type=int,
        default=1,
        help="OMP_NUM_THREADS of the lerobot-train process (0: leave it unset; torch then "
        "uses every core, which oversubscribes them next to DataLoader workers)",
    )
    p.add_argument(
        "--train-output",
        type=Path,
        default=None,
        help="lerobot-train output folders go under here (default: a temporary directory)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    return p.parse_args()


def make_policy(observations: str) -> UAVBCPolicy:
    """A fresh ``uav_bc`` policy with the features ``lerobot-train`` derives from a dataset."""
    config = UAVBCConfig(
        observations=observations,
        device="cpu",
        **dataset_policy_features(),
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


def unused_image_features(root: Path, observations: str) -> list[str]:
    """The image features of the dataset at ``root`` that ``observations`` does not read."""
    info = json.loads((root / "meta" / "info.json").read_text())
    used = set(input_feature_keys(observations))
    return sorted(
        k
        for k, f in info["features"].items()
        if f.get("dtype") in ("image", "video") and k not in used
    )


def make_slim_copy(root: Path, repo_id: str, observations: str, out: Path) -> dict[str, Any]:
    """Copy the dataset without the image features ``observations`` does not read, with
    LeRobot's ``lerobot-edit-dataset --operation.type=remove_feature``; timed."""
    removed = unused_image_features(root, observations)
    if out.resolve() == root.resolve() or root.resolve().is_relative_to(out.resolve()):
        raise ValueError(f"--slim-root {out} would overwrite the source dataset {root}")
    if out.exists():
        shutil.rmtree(out)
    cmd = [
        str(BIN / "lerobot-edit-dataset"),
        f"--repo_id={repo_id}",
        f"--root={root}",
        f"--new_repo_id={repo_id}_{observations}",
        f"--new_root={out}",
        "--operation.type=remove_feature",
        f"--operation.feature_names={json.dumps(removed)}",
    ]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{(proc.stdout + proc.stderr)[-3000:]}")
    return {"command": cmd, "removed": removed, "wall_s": time.perf_counter() - start}


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_lerobot_train(
    root: Path, repo_id: str, args: argparse.Namespace, output_dir: Path
) -> dict[str, Any]:
    """The real ``lerobot-train`` for ``args.train_steps`` steps (the documented flags): wall
    time, CPU time (user + sys of it and its workers), load average, first/last logged loss."""
    if output_dir.exists():
        shutil.rmtree(output_dir)
    steps = args.train_steps
    log_freq = max(1, min(100, steps // 10))
    cmd = [
        str(BIN / "lerobot-train"),
        "--policy.type=uav_bc",
        f"--policy.observations={args.observations}",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        "--dataset.use_imagenet_stats=false",
        f"--batch_size={args.batch_size}",
        f"--steps={steps}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--env_eval_freq=0",
        "--wandb.enable=false",
        f"--num_workers={args.train_workers}",
        f"--log_freq={log_freq}",
        f"--save_freq={steps}",
        f"--output_dir={output_dir}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    env.pop("OMP_NUM_THREADS", None)
    if args.train_threads > 0:
        env["OMP_NUM_THREADS"] = str(args.train_threads)
    load_before = os.getloadavg()[0]
    cpu_before = _children_cpu_s()
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    cpu = _children_cpu_s() - cpu_before
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise RuntimeError(f"lerobot-train failed ({proc.returncode}):\n{log[-4000:]}")
    (output_dir / "lerobot_train.log").write_text(log)
    lines = STEP_RE.findall(log)
    return {
        "command": cmd,
        "dataset_root": str(root),
        "steps": steps,
        "num_workers": args.train_workers,
        "omp_num_threads": args.train_threads or None,
        "wall_s": wall,
        "cpu_s": cpu,
        "load_average_1min": (load_before, os.getloadavg()[0]),
        "loss_first_logged": float(lines[0][1]) if lines else None,
        "loss_last_logged": float(lines[-1][1]) if lines else None,
        "updt_s_last": float(lines[-1][2]) if lines else None,
        "data_s_last": float(lines[-1][3]) if lines else None,
        "log": str(output_dir / "lerobot_train.log"),
    }


def main() -> None:
    """Run the benchmarks and print a summary (and JSON with ``--json``)."""
    args = parse_args()
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()[0]
    updates = bench_updates(args.observations, args.batch_size, args.iterations)
    slim: dict[str, Any] | None = None
    slim_loading: list[dict[str, float]] = []
    trains: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="bench_bc_") as tmp:
        root = args.dataset_root
        if root is None:
            root = Path(tmp) / "ds"
            write_synthetic_dataset(root, args.repo_id, args.synthetic_frames)
        loading = bench_loading(
            root, args.repo_id, args.batch_size, args.num_workers, args.data_batches
        )
        roots = [(root, args.repo_id, "full")]
        if args.slim_copy:
            slim_root = args.slim_root or Path(tmp) / f"slim_{args.observations}"
            slim = make_slim_copy(root, args.repo_id, args.observations, slim_root)
            slim_loading = bench_loading(
                slim_root,
                f"{args.repo_id}_{args.observations}",
                args.batch_size,
                args.num_workers,
                args.data_batches,
            )
            roots.append((slim_root, f"{args.repo_id}_{args.observations}", "slim"))
        if args.train_steps > 0:
            out_base = args.train_output or Path(tmp) / "train"
            for ds_root, ds_repo, label in roots:
                run = run_lerobot_train(ds_root, ds_repo, args, out_base / label)
                trains.append({"dataset": label, **run})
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
        "slim_copy": slim,
        "loading_slim_copy": slim_loading,
        "lerobot_train": trains,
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
    if slim is not None:
        print(
            f"  slim copy (lerobot-edit-dataset, without {', '.join(slim['removed'])}): "
            f"{slim['wall_s']:.1f} s"
        )
        for r in slim_loading:
            print(
                f"  DataLoader on the slim copy, num_workers={r['num_workers']}: "
                f"{r['ms_per_batch']:.1f} ms/batch"
            )
    for t in trains:
        print(
            f"  lerobot-train {t['steps']} steps on the {t['dataset']} dataset, "
            f"--num_workers={t['num_workers']}, OMP_NUM_THREADS={t['omp_num_threads']}: "
            f"{t['wall_s'] / 60:.2f} min wall, "
            f"{t['cpu_s'] / 60:.2f} min CPU (user+sys), load {t['load_average_1min'][0]:.1f} -> "
            f"{t['load_average_1min'][1]:.1f}; loss {t['loss_first_logged']} -> "
            f"{t['loss_last_logged']}"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
