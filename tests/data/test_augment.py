"""Augmentation: the flip transform, action noise, and ``uav-augment`` end to end."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from uav_lerobot.data.augment import (
    AugmentError,
    add_action_noise,
    augment_dataset,
    augmentation_label,
    flip_frame,
    mirror_spawn,
    variants,
)
from uav_lerobot.data.augment_cli import main as augment_main
from uav_lerobot.data.features import decode_frame, frame_from_step
from uav_lerobot.data.provenance import episode_provenance, parse_task
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.reactive import ReactiveWanderer
from uav_lerobot.scenes.transforms import write_mirrored_scene

BIN = Path(sys.executable).parent
_FLOAT = st.floats(-1e6, 1e6, width=32)
_IDS = st.integers(0, 5)


# ---------------------------------------------------------------- flip_frame
def _frames(batch: tuple[int, ...] = ()) -> st.SearchStrategy[dict[str, np.ndarray]]:
    def arr(shape: tuple[int, ...], dtype: type, elements: st.SearchStrategy):
        return hnp.arrays(dtype, batch + shape, elements=elements)

    return st.fixed_dictionaries(
        {
            "depth": arr((48, 64), np.float32, _FLOAT),
            "semantic": arr((48, 64), np.uint8, _IDS),
            "occupancy": arr((64, 64), np.uint8, st.integers(0, 3)),
            "depth_line": arr((64,), np.float32, _FLOAT),
            "semantic_line": arr((64,), np.uint8, _IDS),
            "linear_velocity": arr((3,), np.float32, _FLOAT),
            "angular_velocity": arr((3,), np.float32, _FLOAT),
            "frontier_guide": arr((3,), np.float32, _FLOAT),
            "pose": arr((4,), np.float32, _FLOAT),
            "action": arr((2,), np.float32, _FLOAT),
            "reward": arr((1,), np.float32, _FLOAT),
            "done": arr((1,), np.bool_, st.booleans()),
            "coverage": arr((1,), np.float32, _FLOAT),
        }
    )


@settings(max_examples=40, deadline=None)
@given(st.one_of(_frames(), _frames((2,))))
def test_flipping_twice_is_the_identity(frame: dict[str, np.ndarray]) -> None:
    before = {k: v.copy() for k, v in frame.items()}
    twice = flip_frame(flip_frame(frame))
    assert twice.keys() == frame.keys()
    for key, value in frame.items():
        np.testing.assert_array_equal(twice[key], value, err_msg=key)
        assert twice[key].dtype == value.dtype and twice[key].shape == value.shape
        np.testing.assert_array_equal(frame[key], before[key])  # the input is left alone


@settings(max_examples=20, deadline=None)
@given(_frames())
def test_flip_mirrors_columns_and_negates_the_lateral_components(f: dict) -> None:
    g = flip_frame(f)
    for key in ("depth", "semantic", "occupancy"):
        np.testing.assert_array_equal(g[key][:, 63], f[key][:, 0])  # leftmost -> rightmost
        np.testing.assert_array_equal(g[key][:, ::-1], f[key])
    for key in ("depth_line", "semantic_line"):
        np.testing.assert_array_equal(g[key], f[key][::-1])
    signs = {
        "linear_velocity": [1, -1, 1],  # vx, vy, vz
        "angular_velocity": [-1, 1, -1],  # wx, wy, wz: a pseudovector
        "frontier_guide": [1, -1, 1],  # cos and sin of its bearing, distance
        "pose": [1, -1, 1, -1],  # x, y, z, yaw
        "action": [1, -1],  # forward, yaw rate
    }
    for key, s in signs.items():
        np.testing.assert_array_equal(g[key], f[key] * np.array(s, np.float32), err_msg=key)
    for key in ("reward", "done", "coverage"):
        np.testing.assert_array_equal(g[key], f[key])


def test_mirror_spawn_and_labels() -> None:
    assert mirror_spawn([1.5, 2.0, 1.2, 0.5]) == [1.5, -2.0, 1.2, -0.5]
    assert mirror_spawn([1.0, 0.0, 1.2, 0.0]) == [1.0, 0.0, 1.2, 0.0]
    assert str(mirror_spawn([1.0, 0.0, 1.2, 0.0])[1]) == "0.0"  # no negative zero
    assert augmentation_label(False, None) == "none"
    assert augmentation_label(True, None) == "flip"
    assert augmentation_label(False, 0.05) == "noise(std=0.05)"
    assert augmentation_label(True, 0.05) == "flip+noise(std=0.05)"
    labels = [v.label(0.05) for v in variants(True, 0.05, 2)]
    assert labels == ["none", "flip"] + ["noise(std=0.05)", "flip+noise(std=0.05)"] * 2
    assert [v.label(0.0) for v in variants(True, 0.0, 3)] == ["none", "flip"]
    assert [v.label(0.1) for v in variants(False, 0.1, 1)] == ["none", "noise(std=0.1)"]


# ---------------------------------------------------------------- replay in the mirrored scene
def _fly(spawn: tuple[float, float, float], steps: int, seed: int) -> list[dict]:
    """A short episode on ``tiny``: the reactive pilot, with a random action every 3rd step,
    as decoded dataset frames (through the dataset encoding)."""
    env = ExploreEnv(scene="tiny", observations="all", spawn=spawn)
    obs, info = env.reset(seed=seed)
    pilot, rng = ReactiveWanderer(), np.random.default_rng(seed)
    frames = []
    for t in range(steps):
        a = pilot.act(env, obs) if t % 3 else rng.uniform((0, -1), (1, 1)).astype(np.float32)
        next_obs, reward, terminated, truncated, next_info = env.step(a)
        truncated = truncated or (not terminated and t == steps - 1)  # our time limit
        end = terminated or truncated
        raw = frame_from_step(obs, a, reward, end, next_info["is_success"], info, truncated)
        frames.append(decode_frame(raw, depth_unit="m"))
        obs, info = next_obs, next_info
        if end:
            break
    env.close()
    return frames


# Spawns: off the 0.1 m grid lines (exact; the second flight ends in a collision), and on one
# (y = 1.5 m: a few occupancy cells differ, see docs/augmentation.md).
@pytest.mark.parametrize(
    ("spawn", "seed", "max_cells"),
    [((2.5123, 2.2371, 0.3), 0, 0), ((6.4171, 2.8629, 2.1), 1, 0), ((7.0, 1.5, 0.0), 0, 4)],
)
def test_flipped_episode_replays_in_the_mirrored_scene(
    spawn: tuple[float, float, float], seed: int, max_cells: int, tmp_path: Path
) -> None:
    """Replaying the flipped actions from the mirrored spawn in the mirrored scene reproduces
    the flipped observations: bit-exact, except the occupancy map of a drone whose position
    lies exactly on a grid line (a handful of cells, ``max_cells`` per frame)."""
    frames = _fly(spawn, steps=40, seed=seed)
    assert len(frames) >= 10
    flipped = [flip_frame(f) for f in frames]
    x, y, _, yaw = mirror_spawn([spawn[0], spawn[1], 1.2, spawn[2]])
    env = ExploreEnv(
        scene=str(write_mirrored_scene("tiny", tmp_path)), spawn=(x, y, yaw), observations="all"
    )
    obs, info = env.reset(seed=0)
    cells = []
    for t, f in enumerate(flipped):
        for key in ("depth", "depth_line"):
            np.testing.assert_allclose(obs[key], f[key], atol=1e-4, rtol=0, err_msg=f"{key} {t}")
        for key in ("semantic", "semantic_line"):
            np.testing.assert_array_equal(obs[key], f[key], err_msg=f"{key} {t}")
        cells.append(int(np.count_nonzero(obs["occupancy"] != f["occupancy"])))
        for key in ("linear_velocity", "angular_velocity"):
            np.testing.assert_allclose(obs[key], f[key], atol=1e-5, err_msg=f"{key} {t}")
        np.testing.assert_allclose(info["pose"], f["pose"], atol=1e-5, err_msg=f"pose {t}")
        n_cells = env.runtime.grid.total_explorable
        assert abs(info["coverage"] - f["coverage"][0]) <= max_cells / n_cells + 1e-7
        obs, reward, terminated, _, info = env.step(f["action"])
        new_cells = 0.1 * max_cells  # the reward pays 0.1 per newly observed cell
        assert reward == pytest.approx(float(f["reward"][0]), abs=1e-4 + new_cells), t
        assert terminated == (f["done"][0] and not f["truncated"][0]), t
    env.close()
    assert max(cells) <= max_cells, cells
    if max_cells == 0:
        assert any(f["action"][1] > 0.1 for f in flipped) and any(
            f["action"][1] < -0.1 for f in flipped
        )  # it did turn both ways


# ---------------------------------------------------------------- noise
def test_action_noise_has_the_requested_std_and_respects_the_bounds() -> None:
    rng = np.random.default_rng(0)
    interior = np.tile(np.array([0.5, 0.0], np.float32), (20000, 1))
    for std in (0.02, 0.05, 0.1):
        noise = add_action_noise(interior, std, rng) - interior
        assert np.all(np.abs(noise.mean(axis=0)) < 4 * std / np.sqrt(len(noise)))
        np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.03)
    edge = rng.uniform((0, -1), (1, 1), (20000, 2)).astype(np.float32)
    noisy = add_action_noise(edge, 0.3, rng)
    assert noisy.dtype == np.float32
    assert noisy[:, 0].min() == 0.0 and noisy[:, 0].max() == 1.0  # clipped, and reached
    assert noisy[:, 1].min() == -1.0 and noisy[:, 1].max() == 1.0
    again = add_action_noise(edge, 0.3, np.random.default_rng(7))
    np.testing.assert_array_equal(again, add_action_noise(edge, 0.3, np.random.default_rng(7)))
    with pytest.raises(ValueError):
        add_action_noise(edge, -0.1, rng)


# ---------------------------------------------------------------- end to end
def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _episodes(repo_id: str, root: Path) -> tuple[LeRobotDataset, list[list[dict]]]:
    ds = LeRobotDataset(repo_id, root=root, depth_output_unit="m")
    out = []
    for ep in ds.meta.episodes:
        rows = range(int(ep["dataset_from_index"]), int(ep["dataset_to_index"]))
        out.append([decode_frame(ds[i], depth_unit="m") for i in rows])
    return ds, out


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short reactive episodes on ``tiny`` recorded by ``uav-record``."""
    root = tmp_path_factory.mktemp("augment") / "src"
    subprocess.run(
        [str(BIN / "uav-record"), "--expert=reactive", "--scene=tiny", "--episodes=2",
         "--seed=3", "--time-limit-s=2", "--repo-id=local/src", f"--root={root}",
         "--progress=false"],
        check=True, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    return root


@pytest.fixture(scope="module")
def augmented(source: Path) -> tuple[Path, list[str], dict[str, str]]:
    """``uav-augment`` (flip and one noisy copy) run on ``source`` in a subprocess: the output
    root, the arguments and the source's file digests before the run."""
    before = _digest(source)
    out = source.parent / "aug"
    args = ["--repo-id=local/src", f"--root={source}", "--flip=true", "--action-noise=0.05",
            "--out-repo-id=local/src_aug", f"--out-root={out}", "--seed=5",
            "--progress=false"]  # fmt: skip
    proc = subprocess.run(
        [str(BIN / "uav-augment"), *args], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert "8 episodes" in proc.stderr
    return out, args, before


EXPECTED = ["none", "flip", "noise(std=0.05)", "flip+noise(std=0.05)"] * 2


@pytest.mark.slow
def test_uav_augment_writes_originals_mirrors_and_noisy_copies(source: Path, augmented) -> None:
    out, _, before = augmented
    assert _digest(source) == before  # the source is byte-identical
    _, src_eps = _episodes("local/src", source)
    ds, eps = _episodes("local/src_aug", out)  # LeRobot loads it
    assert ds.num_episodes == 4 * len(src_eps) == 8  # originals + flipped + 2 noisy
    assert len(ds) == 4 * sum(len(e) for e in src_eps)

    src_prov, prov = episode_provenance(source), episode_provenance(out)
    assert [p["augmentation"] for p in prov] == EXPECTED
    tasks = [parse_task(ep["tasks"][0])[1] for ep in ds.meta.episodes]  # the task-string copy
    assert [t["augmentation"] for t in tasks] == EXPECTED
    for i, p in enumerate(prov):
        s = src_prov[i // 4]
        flipped, noisy = "flip" in p["augmentation"], "noise" in p["augmentation"]
        assert p["source_episode"] == i // 4 and p["source_repo_id"] == "local/src"
        assert (p["scene"], p["expert"], p["seed"]) == (s["scene"], "reactive", s["seed"])
        assert p["spawn"] == (mirror_spawn(s["spawn"]) if flipped else s["spawn"])
        assert tasks[i]["spawn"] == p["spawn"] and p["steps"] == s["steps"]
        assert p.get("noise_std") == (0.05 if noisy else None)
        ep, ref = eps[i], [flip_frame(f) for f in src_eps[i // 4]] if flipped else src_eps[i // 4]
        assert ep[0]["pose"][1] == pytest.approx(p["spawn"][1], abs=1e-4)
        for f, r in zip(ep, ref, strict=True):
            for key in r.keys() - {"action"}:
                np.testing.assert_array_equal(f[key], r[key], err_msg=key)
        actions, ref_actions = (
            np.stack([f["action"] for f in ep]),
            np.stack([r["action"] for r in ref]),
        )
        if noisy:
            assert not np.array_equal(actions, ref_actions)
            assert np.all((actions >= [0, -1]) & (actions <= [1, 1]))
            assert np.abs(actions - ref_actions).max() < 0.05 * 6
        else:
            np.testing.assert_array_equal(actions, ref_actions)

    # meta/stats.json holds the new data's stats: originals and mirrors cancel the yaw rate.
    stats = json.loads((out / "meta/stats.json").read_text())
    actions = np.stack([f["action"] for e in eps for f in e])
    lin = np.stack([f["linear_velocity"] for e in eps for f in e])
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(axis=0), atol=1e-6)
    np.testing.assert_allclose(stats["action"]["std"], actions.std(axis=0), atol=1e-5)
    assert stats["action"]["count"] == [len(actions)]
    assert abs(stats["action"]["mean"][1]) < 0.02
    clean = np.stack([f["action"] for e in eps[:2] + eps[4:6] for f in e])
    assert abs(clean[:, 1].mean()) < 1e-7  # originals + mirrors alone: exactly symmetric
    np.testing.assert_allclose(stats["observation.linear_velocity"]["mean"], lin.mean(0), atol=1e-6)
    assert abs(stats["observation.linear_velocity"]["mean"][1]) < 1e-6


@pytest.mark.slow
def test_overwrite_interrupt_and_resume_reproduce_the_same_dataset(
    source: Path, augmented, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, args, before = augmented
    assert augment_main(args) == 2  # refuses the existing output
    again = tmp_path / "again"
    again.mkdir()
    (again / "junk.txt").write_text("replaced by --overwrite=true")
    argv = [a if not a.startswith("--out-root=") else f"--out-root={again}" for a in args]

    from uav_lerobot.data.recorder import DatasetRecorder

    save, calls = DatasetRecorder.save_episode, []

    def interrupted_save(self: DatasetRecorder, record: dict) -> int:
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt  # Ctrl-C while writing the 4th episode
        return save(self, record)

    monkeypatch.setattr(DatasetRecorder, "save_episode", interrupted_save)
    assert augment_main([*argv, "--overwrite=true"]) == 130
    monkeypatch.undo()
    assert not (again / "junk.txt").exists()
    assert LeRobotDataset("local/src_aug", root=again).num_episodes == 3  # all loadable
    assert augment_main([*argv, "--resume=true", "--seed=6"]) == 2  # other settings: refused
    assert augment_main([*argv, "--resume=true"]) == 0
    assert _digest(source) == before

    _, expected = _episodes("local/src_aug", out)
    _, resumed = _episodes("local/src_aug", again)
    assert [p["augmentation"] for p in episode_provenance(again)] == EXPECTED
    for e, r in zip(expected, resumed, strict=True):  # same seed, same dataset
        for fe, fr in zip(e, r, strict=True):
            for key in fe:
                np.testing.assert_array_equal(fe[key], fr[key], err_msg=key)


@pytest.mark.slow
def test_successful_only_copies_the_episodes_that_reached_the_goal(
    source: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """The source's two 2 s episodes both end below the goal; mark the second a success in a
    copy's sidecar: only it (and its mirror image) is written, with its provenance."""
    assert [p["success"] for p in episode_provenance(source)] == [False, False]
    args = ["--repo-id=local/src", "--flip=true", "--successful-only=true", "--progress=false"]
    assert augment_main([*args, f"--root={source}", f"--out-root={tmp_path / 'none'}"]) == 2
    assert "no episode reached the coverage goal" in capsys.readouterr().err
    src = tmp_path / "src"
    shutil.copytree(source, src)
    sidecar = json.loads((src / "meta/uav_provenance.json").read_text())
    sidecar["1"]["success"] = True
    (src / "meta/uav_provenance.json").write_text(json.dumps(sidecar))
    summary = augment_dataset(
        "local/src", "local/ok", src, tmp_path / "ok", flip=True, successful_only=True,
        progress=False,
    )  # fmt: skip
    assert (summary.source_episodes, summary.episodes) == (1, 2)
    prov = episode_provenance(tmp_path / "ok")
    assert [(p["source_episode"], p["augmentation"]) for p in prov] == [(1, "none"), (1, "flip")]
    assert prov[0]["seed"] == episode_provenance(source)[1]["seed"]
    del sidecar["0"]["success"]  # an outcome missing: it cannot choose
    (src / "meta/uav_provenance.json").write_text(json.dumps(sidecar))
    with pytest.raises(AugmentError, match="no recorded outcome"):
        augment_dataset("local/src", "local/x", src, tmp_path / "x", successful_only=True)


def test_refusals(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    src = tmp_path / "src"
    (src / "meta").mkdir(parents=True)
    (src / "meta/info.json").write_text("{}")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("mine")
    base = ["--repo-id=local/src", f"--root={src}", "--out-repo-id=local/x"]
    assert augment_main([*base, f"--out-root={busy}"]) == 2
    assert "--overwrite=true" in capsys.readouterr().err
    assert (busy / "keep.txt").read_text() == "mine"
    assert augment_main([*base, f"--out-root={src / 'inner'}", "--overwrite=true"]) == 2
    assert "outside the source" in capsys.readouterr().err
    assert augment_main([*base, f"--out-root={tmp_path}", "--overwrite=true"]) == 2
    assert "outside the source" in capsys.readouterr().err  # it would delete the source
    assert augment_main([*base, f"--out-root={tmp_path / 'o'}", "--flip=false"]) == 2
    assert "nothing to do" in capsys.readouterr().err
    assert augment_main([*base, f"--out-root={tmp_path / 'o'}"]) == 2
    assert "not a uav-lerobot dataset" in capsys.readouterr().err
    assert augment_main([*base, f"--out-root={busy}", "--overwrite=true"]) == 2
    assert "not a uav-lerobot dataset" in capsys.readouterr().err
    assert (busy / "keep.txt").read_text() == "mine"  # a bad source deletes nothing
    assert augment_main(["--root=" + str(tmp_path / "none"), f"--out-root={tmp_path / 'o'}"]) == 2
    assert "no LeRobot dataset" in capsys.readouterr().err
    with pytest.raises(AugmentError, match="noise-copies"):
        augment_dataset("local/src", "local/x", src, tmp_path / "o", action_noise=0.1,
                        noise_copies=0)  # fmt: skip
    with pytest.raises(AugmentError, match="exclude"):
        augment_dataset("local/src", "local/x", src, busy, overwrite=True, resume=True)
    assert not (tmp_path / "o").exists() and src.is_dir() and busy.is_dir()
