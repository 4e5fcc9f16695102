"""Fixtures of the ``uav_bc`` tests: env observations stored in a real LeRobot dataset, policies
built from the dataset schema, and (slow) a real ``uav-record`` + ``lerobot-train`` run whose
checkpoint other tests under ``tests/policies/`` reuse (``trained_uav_bc_checkpoint``: the
``pretrained_model/`` folder; for ``lerobot-eval --policy.path=...``)."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from lerobot.configs import FeatureType

import uav_lerobot.envs  # noqa: F401  (registers the gym id)
from uav_lerobot.data.features import dataset_features, frame_from_step

BIN = Path(sys.executable).parent
TRAIN_STEPS = 30
#: Training-loss lines of ``lerobot-train``'s log (``step:5 smpl:80 ... loss:0.613 ...``).
LOSS_RE = re.compile(r"step:(\d+) .*? loss:([0-9.]+)")


@dataclass(frozen=True)
class EnvFrames:
    """Env observations and the dataset that stores them, frame for frame."""

    observations: list[dict[str, np.ndarray]]
    dataset: Any  # the LeRobotDataset, reopened from disk


@dataclass(frozen=True)
class TrainingRun:
    """A finished ``lerobot-train --policy.type=uav_bc`` run."""

    output_dir: Path
    pretrained_model: Path
    steps: int
    log: str

    def losses(self) -> list[tuple[int, float]]:
        """``(step, loss)`` of every logged training step."""
        return [(int(s), float(v)) for s, v in LOSS_RE.findall(self.log)]


def _env_observations(steps: int) -> list[dict[str, np.ndarray]]:
    env = gym.make("uav_lerobot/Explore-v0", scene="tiny", observations="all")
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    observations = [obs]
    for _ in range(steps - 1):
        obs, *_ = env.step(np.array([rng.uniform(0.3, 1.0), rng.uniform(-1, 1)], np.float32))
        observations.append(obs)
    env.close()
    return observations


@pytest.fixture(scope="module")
def env_frames(tmp_path_factory: pytest.TempPathFactory) -> EnvFrames:
    """Six consecutive env observations of the tiny scene (moving, so velocities are non-zero)
    and a finalized LeRobot dataset holding them as ``uav-record`` writes them."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    observations = _env_observations(6)
    root = tmp_path_factory.mktemp("env_frames") / "ds"
    ds = LeRobotDataset.create(
        "local/env_frames", fps=4, features=dataset_features(), root=root, use_videos=False
    )
    info = {"pose": np.zeros(4, np.float32), "coverage": 0.0}
    for obs in observations:
        ds.add_frame(frame_from_step(obs, np.array([0.5, 0.0]), 0.0, False, False, info))
    ds.save_episode()
    ds.finalize()
    return EnvFrames(observations, LeRobotDataset("local/env_frames", root=root))


@pytest.fixture
def make_config() -> Callable[..., object]:
    """``make_config(observations="O4", drop=(), **fields)``: a ``UAVBCConfig`` whose features
    are those ``lerobot-train`` derives from a uav-lerobot dataset, minus the keys ``drop``."""
    from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
    from lerobot_policy_uav.observations import dataset_input_features

    def make(observations: str = "O4", drop: tuple[str, ...] = (), **fields: object) -> object:
        features = {k: v for k, v in dataset_input_features().items() if k not in drop}
        return UAVBCConfig(
            observations=observations,
            device="cpu",
            input_features={k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
            output_features={k: v for k, v in features.items() if v.type is FeatureType.ACTION},
            **fields,
        )

    return make


def _run(cmd: list[str], cwd: Path, timeout: float) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{log[-4000:]}"
    return log


@pytest.fixture(scope="session")
def recorded_tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Root of a 2-episode frontier-expert dataset of the tiny scene (real ``uav-record``)."""
    work = tmp_path_factory.mktemp("recorded")
    root = work / "tiny"
    _run(
        [
            str(BIN / "uav-record"),
            "--expert=frontier",
            "--scene=tiny",
            "--episodes=2",
            "--seed=0",
            "--progress=false",
            "--repo-id=local/tiny",
            f"--root={root}",
        ],
        cwd=work,
        timeout=300,
    )
    return root


@pytest.fixture(scope="session")
def uav_bc_training_run(
    recorded_tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory
) -> TrainingRun:
    """A real ``lerobot-train --policy.type=uav_bc`` run (O4, 30 steps, batch 16) on
    :func:`recorded_tiny_dataset`."""
    work = tmp_path_factory.mktemp("train")
    output_dir = work / "out"
    log = _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=uav_bc",
            "--dataset.repo_id=local/tiny",
            f"--dataset.root={recorded_tiny_dataset}",
            "--policy.observations=O4",
            f"--steps={TRAIN_STEPS}",
            "--batch_size=16",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--dataset.use_imagenet_stats=false",
            f"--output_dir={output_dir}",
            "--log_freq=5",
            f"--save_freq={TRAIN_STEPS}",
            "--env_eval_freq=0",
            "--wandb.enable=false",
            "--num_workers=0",
        ],
        cwd=work,
        timeout=900,
    )
    return TrainingRun(
        output_dir, output_dir / "checkpoints/last/pretrained_model", TRAIN_STEPS, log
    )


@pytest.fixture(scope="session")
def trained_uav_bc_checkpoint(uav_bc_training_run: TrainingRun) -> Path:
    """The ``pretrained_model/`` folder of :func:`uav_bc_training_run` (O4)."""
    return uav_bc_training_run.pretrained_model
