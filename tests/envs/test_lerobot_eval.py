"""End to end: the real ``lerobot-eval`` and ``lerobot-train`` on ``--env.type=uav_explore``
(slow), and the env plugin's downscaled render frames, which ``lerobot-eval`` keeps in memory for
its videos."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import av
import numpy as np
import pytest
from lerobot.envs.factory import make_env
from lerobot.envs.utils import NEW_ROLLOUT_OPTION
from lerobot_env_uav import UavExploreEnvConfig
from lerobot_env_uav.wrappers import downscale_frame

from uav_lerobot.testing.cli import run_cli

BIN = Path(sys.executable).parent
CLI_TIMEOUT_S = 400
# ``recorded_tiny_dataset`` and ``trained_uav_bc_checkpoint`` (a real ``uav-record`` dataset of
# ``tiny`` and a real ``lerobot-train --policy.type=uav_bc`` O4 checkpoint trained on it) come
# from ``tests/conftest.py``, session-scoped: the training is shared with ``tests/policies/``.


def _run(args: list[str], cwd: Path) -> str:
    """Run a CLI of this venv; fail the test with its output tail if it fails."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    return run_cli(args, cwd, CLI_TIMEOUT_S, env)


def _rendered_frames(render_downscale: int, steps: int = 6) -> list[np.ndarray]:
    """Top-down frames of one ``uav_explore`` sub-env (tiny scene, fixed start 0, fixed
    actions), rendered the way ``lerobot-eval`` renders them (``vec.envs[i].render()``)."""
    cfg = UavExploreEnvConfig(scene="tiny", spawn=0, render_downscale=render_downscale)
    vec = make_env(cfg, n_envs=1)["uav_explore"][0]
    try:
        vec.reset(seed=[0], options={NEW_ROLLOUT_OPTION: True})
        frames = [vec.envs[0].render()]
        for _ in range(steps):
            vec.step(np.array([[0.6, 0.3]], np.float32))
            frames.append(vec.envs[0].render())
        return frames
    finally:
        vec.close()


def test_downscale_frame_averages_blocks_and_drops_the_ragged_edge() -> None:
    frame = np.zeros((5, 7, 3), np.uint8)
    frame[0, 0] = 255  # one bright pixel in the top-left 2x2 block: mean 63.75 -> 64
    frame[2:4, 2:4] = (10, 20, 30)  # a uniform block stays exactly as it is
    small = downscale_frame(frame, 2)
    assert small.shape == (2, 3, 3) and small.dtype == np.uint8
    assert small[0, 0].tolist() == [64, 64, 64]
    assert small[1, 1].tolist() == [10, 20, 30]
    assert small.sum() == 3 * 64 + 60
    assert downscale_frame(frame, 1) is frame
    with pytest.raises(ValueError, match=">= 1"):
        downscale_frame(frame, 0)
    with pytest.raises(ValueError, match="smaller than"):
        downscale_frame(frame, 6)


@pytest.mark.parametrize("factor", [2, 4])
def test_render_downscale_shrinks_the_frames_lerobot_eval_keeps(factor: int) -> None:
    full = _rendered_frames(1)
    small = _rendered_frames(factor)
    height, width, _ = full[0].shape
    assert len(small) == len(full)
    for big, frame in zip(full, small, strict=True):
        assert frame.shape == (height // factor, width // factor, 3)
        assert frame.dtype == np.uint8
        np.testing.assert_array_equal(frame, downscale_frame(big, factor))
    # The memory of a rollout's frames (what lerobot-eval stacks for a video) shrinks factor**2.
    assert sum(f.nbytes for f in small) * factor**2 <= sum(f.nbytes for f in full)
    assert not np.array_equal(small[0], small[-1])  # the drone moved: frames are live renders


def test_render_downscale_is_validated_and_defaults_to_2() -> None:
    assert UavExploreEnvConfig().render_downscale == 2
    with pytest.raises(ValueError, match="render_downscale"):
        UavExploreEnvConfig(render_downscale=0)


def _video_frame_shape(path: Path) -> tuple[int, int]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return stream.codec_context.height, stream.codec_context.width


@pytest.mark.slow
@pytest.mark.parametrize(
    ("batch_size", "render_downscale"), [(1, 1), (2, 4)], ids=["sync-full", "async-quarter"]
)
def test_lerobot_eval_reports_success_and_videos(
    trained_uav_bc_checkpoint: Path, tmp_path: Path, batch_size: int, render_downscale: int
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
            f"--env.render_downscale={render_downscale}",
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
    height, width, _ = _rendered_frames(1, steps=0)[0].shape
    expected = (height // render_downscale, width // render_downscale)
    expected = tuple(n - n % 2 for n in expected)  # LeRobot's writer crops odd sides (yuv420p)
    assert all(_video_frame_shape(p) == expected for p in videos)


@pytest.mark.slow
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
