"""End to end: the real ``lerobot-eval`` and ``lerobot-train`` on ``--env.type=uav_explore``."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
CLI_TIMEOUT_S = 400
POLICY_CONFTEST = Path(__file__).resolve().parents[1] / "policies" / "conftest.py"


def _load_policy_fixtures() -> ModuleType:
    """``tests/policies/conftest.py`` as a module: its fixtures are only visible below
    ``tests/policies/``, so this module re-exports the ones it uses."""
    spec = importlib.util.spec_from_file_location("uav_policy_test_fixtures", POLICY_CONFTEST)
    assert spec is not None and spec.loader is not None, POLICY_CONFTEST
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(module)
    return module


_policy_fixtures = _load_policy_fixtures()
#: A 2-episode frontier-expert dataset of ``tiny`` (real ``uav-record``), and a real
#: ``lerobot-train --policy.type=uav_bc`` O4 checkpoint trained on it.
recorded_tiny_dataset = _policy_fixtures.recorded_tiny_dataset
uav_bc_training_run = _policy_fixtures.uav_bc_training_run
trained_uav_bc_checkpoint = _policy_fixtures.trained_uav_bc_checkpoint


def _run(args: list[str], cwd: Path) -> str:
    """Run a CLI of this venv; fail the test with its output tail if it fails."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=CLI_TIMEOUT_S
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{args[0]} failed ({proc.returncode}):\n{output[-6000:]}"
    return output


@pytest.mark.parametrize("batch_size", [1, 2], ids=["sync", "async"])
def test_lerobot_eval_reports_success_and_videos(
    trained_uav_bc_checkpoint: Path, tmp_path: Path, batch_size: int
) -> None:
    out = tmp_path / "eval"
    n_episodes = batch_size
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={trained_uav_bc_checkpoint}",
            "--env.type=uav_explore",
            "--env.scene=tiny",
            "--env.spawn=eval",
            "--env.time_limit_s=10",
            f"--eval.n_episodes={n_episodes}",
            f"--eval.batch_size={batch_size}",
            "--policy.device=cpu",
            f"--output_dir={out}",
        ],
        cwd=tmp_path,
    )
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == n_episodes
    assert 0.0 <= overall["pc_success"] <= 100.0
    assert math.isfinite(overall["avg_sum_reward"]) and math.isfinite(overall["avg_max_reward"])
    assert info["per_group"]["uav_explore"]["n_episodes"] == n_episodes
    videos = [Path(p) for p in overall["video_paths"]]
    assert len(videos) >= n_episodes
    assert all(p.is_file() and p.stat().st_size > 0 for p in videos)


def test_lerobot_train_runs_in_training_eval(recorded_tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "train"
    log = _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=uav_bc",
            "--policy.observations=O6",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--dataset.repo_id=local/tiny",
            f"--dataset.root={recorded_tiny_dataset}",
            "--dataset.use_imagenet_stats=false",
            "--steps=2",
            "--batch_size=8",
            "--num_workers=0",
            "--log_freq=1",
            "--save_freq=2",
            "--env.type=uav_explore",
            "--env.scene=tiny",
            "--env.observations=O6",
            "--env.spawn=eval",
            "--env.time_limit_s=5",
            "--env_eval_freq=2",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            f"--output_dir={out}",
        ],
        cwd=tmp_path,
    )
    assert "Eval policy at step 2" in log
    assert "pc_success" in log
    video = out / "eval" / "videos_step_000002" / "uav_explore_0" / "eval_episode_0.mp4"
    assert video.is_file() and video.stat().st_size > 0
    saved = json.loads(
        (out / "checkpoints" / "last" / "pretrained_model" / "train_config.json").read_text()
    )
    assert saved["env"]["type"] == "uav_explore" and saved["env"]["spawn"] == "eval"
    assert saved["env"]["features_map"]["semantic_line"] == "observation.semantic_line"
