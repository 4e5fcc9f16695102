"""The dataset feature schema and the frame <-> env conversions, through a real LeRobotDataset."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from uav_lerobot.data import features as F
from uav_lerobot.data.recorder import DatasetRecorder
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.observations import ALL_KEYS
from uav_lerobot.experts.reactive import ReactiveWanderer

REPO = "local/features_roundtrip"
DESIGN_KEYS = {
    "observation.images.depth",
    "observation.images.semantic",
    "observation.occupancy",
    "observation.depth_line",
    "observation.semantic_line",
    "observation.linear_velocity",
    "observation.angular_velocity",
    "observation.pose",
    "action",
    "next.reward",
    "next.done",
    "next.success",
}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[list[dict]]]:
    """Two short reactive episodes on ``tiny``: the dataset root and every frame written."""
    root = tmp_path_factory.mktemp("features") / "ds"
    env = ExploreEnv(scene="tiny", observations="all", seed=3)
    pilot = ReactiveWanderer()
    written: list[list[dict]] = []
    with DatasetRecorder(REPO, root) as rec:
        for episode, steps in enumerate((12, 9)):
            obs, info = env.reset(seed=episode)
            frames = []
            for t in range(steps):
                action = pilot.act(env, obs)
                next_obs, reward, terminated, _, next_info = env.step(action)
                done = t == steps - 1 or terminated
                frame = F.frame_from_step(
                    obs, action, reward, done, next_info["is_success"], info, task="explore"
                )
                frames.append({k: np.copy(v) for k, v in frame.items() if k != "task"})
                rec.add_frame(frame)
                obs, info = next_obs, next_info
                if done:
                    break
            rec.save_episode({"episode": episode})
            written.append(frames)
    return root, written


def test_schema_has_every_design_key_with_names() -> None:
    feats = F.dataset_features()
    assert feats.keys() >= DESIGN_KEYS
    assert F.COVERAGE_KEY in feats and F.TRUNCATED_KEY in feats
    for key, ft in feats.items():
        assert ft["names"], key
        if ft["dtype"] != "image":
            assert len(ft["shape"]) == 1 and len(ft["names"]) == ft["shape"][0], key
    assert feats["action"]["names"] == ["forward", "yaw_rate"]
    assert feats["observation.pose"]["names"] == ["x", "y", "z", "yaw"]
    assert feats[F.DEPTH_KEY]["info"]["is_depth_map"] is True
    assert set(F.OBSERVATION_FEATURES) == set(ALL_KEYS)


def test_palettes_are_identified_by_their_red_channel() -> None:
    for palette in F.CLASS_IMAGE_PALETTES.values():
        assert len(set(palette[:, 0].tolist())) == len(palette)
        lut = F.red_channel_lookup(palette)
        assert np.array_equal(lut[palette[:, 0]], np.arange(len(palette)))
        assert (np.delete(lut, palette[:, 0]) == -1).all()


@settings(max_examples=25, deadline=None)
@given(ids=arrays(np.uint8, (48, 64), elements=st.integers(0, 5)))
def test_class_image_codec_is_lossless(ids: np.ndarray) -> None:
    rgb = F.encode_class_image(ids, F.SEMANTIC_PALETTE)
    assert np.array_equal(F.decode_class_image(rgb, F.SEMANTIC_PALETTE), ids)
    as_lerobot = rgb.transpose(2, 0, 1).astype(np.float32) / 255.0  # (3, H, W) in [0, 1]
    assert np.array_equal(F.decode_class_image(as_lerobot, F.SEMANTIC_PALETTE), ids)


def test_class_image_codec_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="class ids"):
        F.encode_class_image(np.full((4, 4), 4, np.uint8), F.OCCUPANCY_PALETTE)
    foreign = np.zeros((4, 4, 3), np.uint8)
    foreign[..., 0] = 220  # the agent's red with the wrong green/blue
    with pytest.raises(ValueError, match="palette"):
        F.decode_class_image(foreign, F.OCCUPANCY_PALETTE)


def test_raw_frame_round_trip_is_exact() -> None:
    env = ExploreEnv(scene="tiny", observations="all", seed=0)
    obs, info = env.reset(seed=0)
    frame = F.frame_from_step(obs, np.array([1.5, -2.0]), 0.25, True, False, info, task="t")
    out = F.decode_frame(frame, depth_unit="m")
    for key in ALL_KEYS:
        assert out[key].dtype == obs[key].dtype and np.array_equal(out[key], obs[key]), key
    assert out["action"].tolist() == [1.0, -1.0]  # clipped to the action bounds
    assert out["done"].tolist() == [True] and out["success"].tolist() == [False]
    assert np.array_equal(out["pose"], info["pose"])
    with pytest.raises(ValueError, match="depth_unit"):
        F.decode_frame(frame, depth_unit="cm")


def test_lerobot_round_trip(recorded: tuple[Path, list[list[dict]]]) -> None:
    """Every frame reloaded by LeRobot: class maps and vectors bit-exact, depth within 1e-6 m
    (LeRobot's default millimetre output) and exact in metres."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, written = recorded
    flat = [f for episode in written for f in episode]
    ds = LeRobotDataset(REPO, root=root)
    ds_m = LeRobotDataset(REPO, root=root, depth_output_unit="m")
    assert ds.num_episodes == 2 and len(ds) == len(flat)
    for i, frame in enumerate(flat):
        item = ds[i]
        assert item["task"] == "explore"
        assert tuple(item[F.DEPTH_KEY].shape) == (1, 48, 64)
        expected = F.decode_frame(frame, depth_unit="m")
        got = F.decode_frame(item)
        got_m = F.decode_frame(ds_m[i], depth_unit="m")
        for key, value in expected.items():
            if key == "depth":
                assert np.abs(got[key] - value).max() <= 1e-6
                assert np.array_equal(got_m[key], value)
            else:
                assert got[key].dtype == value.dtype, key
                assert np.array_equal(got[key], value), (i, key)
    stats = ds.meta.stats
    assert {"observation.images.semantic", "observation.occupancy", F.DEPTH_KEY} <= stats.keys()


def test_policy_side_id_recovery(recorded: tuple[Path, list[list[dict]]]) -> None:
    """What docs/datasets.md tells the BC policy to do with the float image tensors."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, written = recorded
    item = LeRobotDataset(REPO, root=root)[3]
    for key, env_key in ((F.OCCUPANCY_KEY, "occupancy"), (F.SEMANTIC_KEY, "semantic")):
        lut = torch.from_numpy(F.red_channel_lookup(F.CLASS_IMAGE_PALETTES[key]))
        ids = lut[(item[key][0] * 255).round().long()]
        expected = F.decode_frame(written[0][3], depth_unit="m")[env_key]
        assert torch.equal(ids, torch.from_numpy(expected.astype(np.int64)))


def test_schema_differences() -> None:
    feats = {k: dict(v) for k, v in F.dataset_features().items()}
    assert F.schema_differences(feats) == []
    feats["action"] = {**feats["action"], "shape": [3]}
    del feats["coverage"]
    feats["observation.state"] = {"dtype": "float32", "shape": [3], "names": None}
    problems = F.schema_differences(feats)
    assert "missing feature 'coverage'" in problems
    assert "unexpected feature 'observation.state'" in problems
    assert any(p.startswith("'action' shape") for p in problems)
