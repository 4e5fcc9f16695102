"""Shared fixtures for the whole test suite.

The environment block comes first: ``huggingface_hub`` and LeRobot read these variables when
they are imported, so they must be set before anything imports them. Nothing in the tests may
reach huggingface.co: the Hub defaults to an unused loopback port, offline mode is on, and the
loopback-only client refuses any other host. Hub tests start a :class:`HubServer` and point the
client at it (``hub_env`` in-process, ``hub_subprocess_env`` for CLIs).
"""

import atexit
import os
import shutil
import tempfile

_SESSION_DIR = tempfile.mkdtemp(prefix="uav-lerobot-tests-")
atexit.register(shutil.rmtree, _SESSION_DIR, ignore_errors=True)
os.environ.update(
    HF_HUB_OFFLINE="1",
    HF_HUB_DISABLE_XET="1",
    HF_HUB_DISABLE_TELEMETRY="1",
    WANDB_MODE="disabled",
    HF_HOME=os.path.join(_SESSION_DIR, "hf_home"),
    HF_LEROBOT_HOME=os.path.join(_SESSION_DIR, "lerobot_home"),
    HF_ENDPOINT="http://127.0.0.1:9",  # discard port: nothing listens, nothing defaults to the Hub
)
# Idle OpenMP threads sleep at once instead of spinning: the tests' torch threads, CLI
# subprocesses and vector env workers share the 2 cores. (uav-finetune keeps a user's choice.)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
for _name in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN"):
    os.environ.pop(_name, None)
# Read when ray is imported: a test Ray binds and advertises 127.0.0.1 only, sends no usage
# statistics and never joins a cluster named by the environment.
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
os.environ.pop("RAY_ADDRESS", None)

# A suite started in the background (``nohup``, ``cmd &`` without job control) inherits an
# ignored SIGINT, and so would every CLI it starts: the Ctrl-C tests need the default handler.
import signal

signal.signal(signal.SIGINT, signal.default_int_handler)

# ruff: noqa: E402 - the imports below must follow the environment block
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uav_lerobot.testing import HubServer, install_loopback_only_client

install_loopback_only_client()  # every huggingface_hub request in every test: loopback only

HUB_TOKEN = "dummy-test-token"


@pytest.fixture
def hub_server(tmp_path: Path) -> Iterator[HubServer]:
    """A fresh loopback Hub server on a free port, storing into ``tmp_path/hub``."""
    with HubServer(tmp_path / "hub") as hub:
        yield hub


@pytest.fixture
def hub_env(hub_server: HubServer, monkeypatch: pytest.MonkeyPatch) -> HubServer:
    """Point this process's ``huggingface_hub`` (and so LeRobot) at ``hub_server``, online, with
    a token. ``HF_ENDPOINT`` was read at import time, so the derived constants and the
    module-level ``HfApi`` behind ``upload_file`` (used by ``DatasetCard.push_to_hub``) are
    patched too."""
    from huggingface_hub import constants, hf_api

    monkeypatch.setattr(constants, "ENDPOINT", hub_server.url)
    monkeypatch.setattr(
        constants,
        "HUGGINGFACE_CO_URL_TEMPLATE",
        hub_server.url + "/{repo_id}/resolve/{revision}/{filename}",
    )
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setattr(hf_api.api, "endpoint", hub_server.url)
    monkeypatch.setenv("HF_TOKEN", HUB_TOKEN)
    return hub_server


@pytest.fixture
def hub_subprocess_env(hub_server: HubServer, tmp_path: Path) -> dict[str, str]:
    """Environment for a CLI subprocess that talks to ``hub_server``."""
    env = dict(os.environ)
    env.update(
        HF_ENDPOINT=hub_server.url,
        HF_TOKEN=HUB_TOKEN,
        HF_HUB_OFFLINE="0",
        HF_HUB_DISABLE_XET="1",
        HF_HOME=str(tmp_path / "sub_hf_home"),
        HF_LEROBOT_HOME=str(tmp_path / "sub_lerobot_home"),
    )
    return env


TINY_FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (3,), "names": None},
    "action": {"dtype": "float32", "shape": (2,), "names": None},
    "observation.images.front": {
        "dtype": "image",
        "shape": (48, 64, 3),
        "names": ["height", "width", "channels"],
    },
}


@pytest.fixture
def tiny_sac_network() -> dict[str, Any]:
    """Network sizes of a ``uav_sac`` policy small enough to build and fly in a test."""
    return {"feature_dim": 16, "hidden_dims": (16,), "encoder_dims": (4,), "encoder_depths": (1,)}


@pytest.fixture
def make_tiny_dataset(tmp_path: Path) -> Callable[..., Path]:
    """Factory: ``make_tiny_dataset(repo_id, root=None, episodes=2, frames=5) -> root`` writes a
    finalized LeRobot v3.0 dataset (fps 4, two float features, one 48x64x3 image, task
    "explore") with seeded random content."""

    def make(repo_id: str, root: Path | None = None, episodes: int = 2, frames: int = 5) -> Path:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        root = root or tmp_path / "datasets" / repo_id
        ds = LeRobotDataset.create(
            repo_id, fps=4, features=TINY_FEATURES, root=root, use_videos=False
        )
        rng = np.random.default_rng(0)
        for _ in range(episodes):
            for _ in range(frames):
                ds.add_frame(
                    {
                        "observation.state": rng.standard_normal(3).astype(np.float32),
                        "action": rng.uniform(-1, 1, 2).astype(np.float32),
                        "observation.images.front": rng.integers(0, 256, (48, 64, 3), np.uint8),
                        "task": "explore",
                    }
                )
            ds.save_episode()
        ds.finalize()
        return root

    return make


# --- Shared slow fixtures: a real ``uav-record`` dataset and a real ``lerobot-train`` run ----
# Session-scoped and defined here once, so ``tests/policies/`` and ``tests/envs/`` (lerobot-eval)
# share one recording and one training run in a full ``pytest tests`` run.

import re
import sys
from dataclasses import dataclass

from uav_lerobot.testing.cli import run_cli

BIN = Path(sys.executable).parent
#: Steps of the shared ``lerobot-train`` run (batch 16, log every 5 steps).
UAV_BC_TRAIN_STEPS = 30
#: Training-loss lines of ``lerobot-train``'s log (``step:5 smpl:80 ... loss:0.613 ...``).
LOSS_RE = re.compile(r"step:(\d+) .*? loss:([0-9.]+)")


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


@pytest.fixture(scope="session")
def recorded_tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Root of a 2-episode frontier-expert dataset of the tiny scene (real ``uav-record``)."""
    work = tmp_path_factory.mktemp("recorded")
    root = work / "tiny"
    run_cli(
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
    :func:`recorded_tiny_dataset`, run once per session (per pytest-xdist worker)."""
    work = tmp_path_factory.mktemp("train")
    output_dir = work / "out"
    log = run_cli(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=uav_bc",
            "--dataset.repo_id=local/tiny",
            f"--dataset.root={recorded_tiny_dataset}",
            "--policy.observations=O4",
            f"--steps={UAV_BC_TRAIN_STEPS}",
            "--batch_size=16",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--dataset.use_imagenet_stats=false",
            f"--output_dir={output_dir}",
            "--log_freq=5",
            f"--save_freq={UAV_BC_TRAIN_STEPS}",
            "--env_eval_freq=0",
            "--wandb.enable=false",
            "--num_workers=0",
        ],
        cwd=work,
        timeout=900,
    )
    return TrainingRun(
        output_dir, output_dir / "checkpoints/last/pretrained_model", UAV_BC_TRAIN_STEPS, log
    )


@pytest.fixture(scope="session")
def trained_uav_bc_checkpoint(uav_bc_training_run: TrainingRun) -> Path:
    """The ``pretrained_model/`` folder of :func:`uav_bc_training_run` (O4), for
    ``lerobot-eval --policy.path=...``, ``uav-eval`` and reload tests."""
    return uav_bc_training_run.pretrained_model


#: Velocity statistics of :func:`make_bc_checkpoint`'s processors (vz, wx, wy constant).
VELOCITY_STATS = {
    "observation.linear_velocity": {
        "mean": np.array([0.3, 0.0, 0.0]),
        "std": np.array([0.2, 0.1, 0.0]),
    },
    "observation.angular_velocity": {"mean": np.zeros(3), "std": np.array([0.0, 0.0, 0.5])},
}


@pytest.fixture
def make_bc_checkpoint() -> Callable[..., Path]:
    """A function writing an untrained (seeded, mean-biased) ``uav_bc`` checkpoint:
    ``make_bc_checkpoint(observations, path, head="gaussian", **network fields)``."""
    return _bc_checkpoint


def _bc_checkpoint(
    observations: str, path: Path, head: str = "gaussian", **network: object
) -> Path:
    import torch
    from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
    from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
    from lerobot_policy_uav.observations import dataset_policy_features
    from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

    config = UAVBCConfig(
        observations=observations,
        device="cpu",
        **dataset_policy_features(),
        head=head,
        **network,
    )
    torch.manual_seed(11)
    policy = UAVBCPolicy(config)
    if head == "gaussian":
        with torch.no_grad():  # make the weights unlike a fresh init (bias the mean head)
            policy.actor.mean.bias.add_(torch.tensor([0.3, -0.2]))
    stats = {
        k: {s: torch.as_tensor(v, dtype=torch.float32) for s, v in d.items()}
        for k, d in VELOCITY_STATS.items()
    }
    pre, post = make_uav_bc_pre_post_processors(config, stats)
    for part in (policy, pre, post):
        part.save_pretrained(path)
    return path


@pytest.fixture(scope="module")
def ray_here() -> Iterator[None]:
    """A Ray of this machine alone for a module's in-process runs (2 CPUs, no dashboard,
    loopback only)."""
    import ray

    ray.init(
        num_cpus=2,
        include_dashboard=False,
        object_store_memory=200 * 1024**2,  # a test's outputs are kB; leave the RAM to others
        logging_level="WARNING",
    )
    try:
        assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
        yield
    finally:
        ray.shutdown()
