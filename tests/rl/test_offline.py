"""Demo mixing: a recorded LeRobot dataset becomes replay transitions, and uav-finetune mixes
them into its batches."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from uav_lerobot.data.features import decode_frame
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.rl import cli
from uav_lerobot.rl.curves import read_rows
from uav_lerobot.rl.offline import load_demonstrations, shaped_rewards


@pytest.mark.slow
def test_recorded_episodes_become_the_same_transitions(recorded_tiny_dataset: Path) -> None:
    space = ExploreEnv(scene="tiny", observations="O4").observation_space
    demos = load_demonstrations("local/tiny", recorded_tiny_dataset, space, progress=False)
    ds = LeRobotDataset("local/tiny", root=recorded_tiny_dataset)
    frames = [decode_frame(ds[i]) for i in range(len(ds))]
    ends = [bool(f["done"][0]) and not bool(f["truncated"][0]) for f in frames]
    truncated_ends = sum(bool(f["done"][0]) and bool(f["truncated"][0]) for f in frames)
    assert demos.size == len(ds) - truncated_ends
    rows = np.flatnonzero(demos.is_start)
    batch = demos.batch(rows)
    # Row order is frame order; each transition's next observation is the next frame.
    stored = [i for i, f in enumerate(frames) if not (f["done"][0] and f["truncated"][0])]
    for k, i in enumerate(stored):
        np.testing.assert_array_equal(
            batch["observation"]["observation.occupancy"][k].numpy(), frames[i]["occupancy"]
        )
        np.testing.assert_array_equal(batch["action"][k].numpy(), frames[i]["action"])
        assert batch["terminated"][k].item() == float(ends[i])
        if not frames[i]["done"][0]:
            np.testing.assert_array_equal(
                batch["next_observation"]["observation.depth_line"][k].numpy(),
                frames[i + 1]["depth_line"],
            )


@pytest.mark.slow
def test_a_copy_without_the_images_gives_the_same_o4_demos(
    recorded_tiny_dataset: Path, tmp_path: Path
) -> None:
    from lerobot.datasets import remove_feature

    images = ["observation.images.depth", "observation.images.semantic"]
    full = LeRobotDataset("local/tiny", root=recorded_tiny_dataset)
    remove_feature(full, images, output_dir=tmp_path / "slim", repo_id="local/slim")
    o4 = ExploreEnv(scene="tiny", observations="O4").observation_space
    slim = load_demonstrations("local/slim", tmp_path / "slim", o4, progress=False)
    reference = load_demonstrations("local/tiny", recorded_tiny_dataset, o4, progress=False)
    rows = np.arange(reference.size)
    a, b = slim.batch(rows), reference.batch(rows)
    for key in b["observation"]:
        np.testing.assert_array_equal(a["observation"][key].numpy(), b["observation"][key].numpy())
    np.testing.assert_array_equal(a["action"].numpy(), b["action"].numpy())
    o3 = ExploreEnv(scene="tiny", observations="O3").observation_space
    with pytest.raises(ValueError, match="lacks observation.images"):
        load_demonstrations("local/slim", tmp_path / "slim", o3, progress=False)


def test_shaped_demo_rewards_add_the_potential_difference_and_telescope() -> None:
    rewards = np.array([1.0, 0.5, -100.0], np.float32)
    guides = np.array([[1, 0, 0.2], [1, 0, 0.1], [0, 1, 0.3]], np.float32)  # L = 3, 1.5, 4.5 m
    weight, gamma = 2.0, 0.9
    shaped = shaped_rewards(rewards, guides, True, weight, gamma)
    phi = -weight * 15.0 * guides[:, 2].astype(np.float64)
    expected = rewards + np.array([gamma * phi[1] - phi[0], gamma * phi[2] - phi[1], -phi[2]])
    np.testing.assert_allclose(shaped, expected, rtol=1e-6)
    discounts = gamma ** np.arange(3)
    assert float(discounts @ (shaped - rewards)) == pytest.approx(-phi[0], rel=1e-6)


@pytest.mark.slow
def test_demos_are_shaped_as_the_training_envs_are(
    recorded_tiny_dataset: Path, tmp_path: Path
) -> None:
    """Each stored reward gains L(s_t) - gamma L(s_t+1) (weight 1), L read off the frames;
    a terminal last frame pays its whole potential back. A dataset without the guide is
    refused."""
    from lerobot.datasets import remove_feature

    space = ExploreEnv(scene="tiny", observations="O4").observation_space
    plain = load_demonstrations("local/tiny", recorded_tiny_dataset, space, progress=False)
    shaped = load_demonstrations(
        "local/tiny", recorded_tiny_dataset, space, progress=False, frontier_shaping=(1.0, 0.99)
    )
    ds = LeRobotDataset("local/tiny", root=recorded_tiny_dataset)
    frames = [decode_frame(ds[i]) for i in range(len(ds))]
    assert plain.size == shaped.size
    rows = np.flatnonzero(plain.is_start)
    delta = (shaped.batch(rows)["reward"] - plain.batch(rows)["reward"]).numpy()
    stored = [i for i, f in enumerate(frames) if not (f["done"][0] and f["truncated"][0])]
    assert len(stored) == len(delta)
    for k, i in enumerate(stored):
        distance = 15.0 * float(frames[i]["frontier_guide"][2])
        following = (
            0.0 if frames[i]["done"][0] else 15.0 * float(frames[i + 1]["frontier_guide"][2])
        )
        assert delta[k] == pytest.approx(distance - 0.99 * following, abs=1e-4)
    full = LeRobotDataset("local/tiny", root=recorded_tiny_dataset)
    remove_feature(
        full, ["observation.frontier_guide"], output_dir=tmp_path / "old", repo_id="local/old"
    )
    with pytest.raises(ValueError, match="--env.frontier_shaping needs to shape its rewards"):
        load_demonstrations("local/old", tmp_path / "old", space, False, (1.0, 0.99))


@pytest.mark.slow
def test_finetune_mixes_demos_into_every_batch(recorded_tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "rlpd"
    args = [
        "--from_scratch=true", "--env.scene=tiny", "--env.time_limit_s=10", "--env.num_envs=2",
        "--env.num_workers=0", "--steps=200", "--prefill=100", "--updates_per_step=0.1",
        "--batch_size=16", "--buffer_size=2000", "--eval.freq=0", "--log_freq=100",
        "--save_freq=200", "--threads=1", "--progress=false", "--feature_dim=8",
        "--hidden_dims=[32,32]", "--encoder_dims=[8]", "--encoder_depths=[1]",
        "--offline.repo_id=local/tiny", f"--offline.root={recorded_tiny_dataset}",
        "--offline.bc_weight=1.0", f"--output_dir={out}",
    ]  # fmt: skip
    assert cli.main(args) == 0
    rows = read_rows(out / "curves.csv")
    assert rows and all(math.isfinite(r["bc_loss"]) for r in rows if r["updates"] > 0)
    from lerobot.configs import PreTrainedConfig

    config = PreTrainedConfig.from_pretrained(out / "checkpoints/last/pretrained_model")
    assert config.critic_layer_norm  # RLPD's LayerNorm critics come with demo mixing


def test_batches_are_split_between_online_and_demo_transitions() -> None:
    from gymnasium import spaces

    from uav_lerobot.rl.buffer import ReplayBuffer
    from uav_lerobot.rl.config import FinetuneConfig, OfflineSection
    from uav_lerobot.rl.finetune import _sample

    space = spaces.Dict({"depth_line": spaces.Box(0, 1e4, (2,), np.float32)})

    def filled(base: float) -> ReplayBuffer:
        buf = ReplayBuffer(64, space)
        obs = {"depth_line": (base + np.arange(10, dtype=np.float32))[:, None].repeat(2, 1)}
        buf.add_episode(obs, np.zeros((10, 2), np.float32), np.zeros(10, np.float32), True)
        return buf

    cfg = FinetuneConfig(
        from_scratch=True, batch_size=16, offline=OfflineSection(repo_id="local/x", ratio=0.25)
    )
    batch = _sample(filled(0.0), filled(1000.0), cfg, np.random.default_rng(0))
    ids = batch["observation"]["observation.depth_line"][:, 0].numpy()
    assert (ids[:12] < 1000).all() and (ids[12:] >= 1000).all()  # 12 online, 4 demo
    assert batch["action"].shape == (16, 2) and batch["next_observation"].keys() == {
        "observation.depth_line"
    }
