"""The thesis's pipeline through the real CLIs: a ``lerobot-train`` uav_bc checkpoint,
fine-tuned by ``uav-finetune``, evaluated by ``lerobot-eval`` and ``uav-eval``."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.configs import PreTrainedConfig

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot
from uav_lerobot.testing.cli import run_cli

BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_bc_checkpoint_is_fine_tuned_and_evaluated_by_lerobot_eval(
    trained_uav_bc_checkpoint: Path, tmp_path: Path
) -> None:
    bc_pilot = load_checkpoint_pilot(trained_uav_bc_checkpoint)
    env = ExploreEnv(scene="tiny", observations="O4")
    obs, _ = env.reset(seed=0)
    bc_action = bc_pilot.act(env, obs)

    out = tmp_path / "bc_sac"
    log = run_cli(
        [
            str(BIN / "uav-finetune"),
            f"--policy.path={trained_uav_bc_checkpoint}",
            "--env.scene=tiny",
            "--env.time_limit_s=20",
            "--env.num_envs=4",
            "--steps=600",
            "--prefill=200",
            "--updates_per_step=0.25",
            "--critic_warmup_updates=50",
            "--batch_size=32",
            "--buffer_size=4000",
            "--eval.scene=tiny",
            "--eval.starts=2",
            "--eval.freq=600",
            "--eval.time_limit_s=5",
            "--log_freq=200",
            "--save_freq=600",
            "--progress=false",
            f"--output_dir={out}",
        ],
        cwd=tmp_path,
        timeout=600,
    )
    assert "600 env steps, 101 updates" in log
    sac = out / "checkpoints/last/pretrained_model"
    config = PreTrainedConfig.from_pretrained(sac)
    assert config.type == "uav_sac" and config.observations == "O4"
    assert json.loads((sac / "train_config.json").read_text())["policy"]["path"] == str(
        trained_uav_bc_checkpoint
    )
    # 51 actor updates (after 50 critic-only ones) at lr 1e-5 move the actor a little.
    sac_action = load_checkpoint_pilot(sac).act(env, obs)
    assert not np.array_equal(sac_action, bc_action)
    assert np.abs(sac_action - bc_action).max() < 0.2

    eval_dir = tmp_path / "eval"
    run_cli(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={sac}",
            "--env.type=uav_explore",
            "--env.scene=tiny",
            "--env.spawn=eval",
            "--env.time_limit_s=10",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            "--env.render_downscale=4",
            "--policy.device=cpu",
            f"--output_dir={eval_dir}",
        ],
        cwd=tmp_path,
        timeout=600,
    )
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1
    assert math.isfinite(overall["avg_sum_reward"])
