"""Benchmark onboard inference: latency per step of an exported ONNX actor (onnxruntime, one
CPU thread) against the same checkpoint in torch as ``uav-eval`` flies it, in one run.

    .venv/bin/python scripts/bench_export.py                          # a new O4 uav_bc policy
    .venv/bin/python scripts/bench_export.py --policy.path=models/bc_sac --steps=2000

Both act on the same observations, one at a time (batch 1, what a drone does): real env
observations of ``train_1`` under random flight. Prints median and p99 latency of each and
their largest action difference; the target is a median <= 1 ms for O4.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np


def _new_checkpoint(folder: Path) -> Path:
    """A freshly initialised O4 ``uav_bc`` checkpoint of the default network."""
    import torch
    from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
    from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
    from lerobot_policy_uav.observations import dataset_policy_features
    from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

    config = UAVBCConfig(
        device="cpu",
        **dataset_policy_features(),
    )
    torch.manual_seed(0)
    for part in (UAVBCPolicy(config), *make_uav_bc_pre_post_processors(config)):
        part.save_pretrained(folder)
    return folder


def _latencies(act, frames: list[dict[str, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    for obs in frames[:20]:  # warm-up
        act(obs)
    times, actions = [], []
    for obs in frames:
        start = time.perf_counter()
        actions.append(act(obs))
        times.append(time.perf_counter() - start)
    return np.array(times) * 1e3, np.array(actions)


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy.path", dest="path", default=None, help="uav_bc/uav_sac checkpoint")
    p.add_argument("--steps", type=int, default=1000, help="timed observations per runtime")
    args = p.parse_args(argv)
    import torch

    from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot
    from uav_lerobot.export.onnx_actor import OnnxActor, export_onnx, random_flight

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        checkpoint = Path(args.path) if args.path else _new_checkpoint(Path(tmp) / "bc")
        onnx_file = export_onnx(checkpoint, Path(tmp) / "policy.onnx")
        pilot = load_checkpoint_pilot(checkpoint)
        actor = OnnxActor(onnx_file, threads=1)
        frames = random_flight(actor.observations, args.steps)
        torch_ms, torch_actions = _latencies(lambda o: pilot.act(None, o), frames)
        onnx_ms, onnx_actions = _latencies(actor.act, frames)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}, torch {torch.__version__}, one thread each; "
        f"{actor.metadata['policy_type']} {actor.observations}, {len(frames)} observations"
    )
    for name, ms in (("torch (uav-eval's pilot)", torch_ms), ("onnxruntime", onnx_ms)):
        print(f"{name}: median {np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms per step")
    print(
        f"onnxruntime is {np.median(torch_ms) / np.median(onnx_ms):.1f}x faster (median); "
        f"largest action difference {np.abs(torch_actions - onnx_actions).max():.2e}; "
        "target: median <= 1 ms"
    )


if __name__ == "__main__":
    main()
