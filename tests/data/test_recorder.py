"""The crash-safe recorder: episodes, pilot control, provenance, pacing, refusals, rollback."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.data.features import decode_frame
from uav_lerobot.data.provenance import episode_provenance, parse_task
from uav_lerobot.data.recorder import (
    JOURNAL_DIR,
    DatasetRecorder,
    RecorderError,
    _deferred_signals,
    record_episode,
    repair_dataset,
)
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.base import EpisodeControl
from uav_lerobot.experts.reactive import ReactiveWanderer

REPO = "local/recorder"
PROV = {
    "scene": "tiny",
    "expert": "reactive",
    "mode": "standard",
    "controller": "ideal",
    "augmentation": "none",
}


class ScriptedControl(ReactiveWanderer):
    """The reactive pilot, asking for ``control`` after ``after`` steps."""

    def __init__(self, control: EpisodeControl, after: int, realtime: bool = False) -> None:
        super().__init__()
        self.script, self.after, self.realtime, self.steps = control, after, realtime, 0

    def reset(self, env: ExploreEnv) -> None:
        self.steps = 0

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.steps += 1
        return super().act(env, obs)

    def control(self) -> EpisodeControl:
        return self.script if self.steps >= self.after else EpisodeControl.CONTINUE


def snapshot(root: Path) -> dict[str, str]:
    """Every path under root (files hashed), to prove nothing changed."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "d"
        for p in sorted(root.rglob("*"))
    }


def load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(REPO, root=root)


@pytest.fixture
def env() -> ExploreEnv:
    return ExploreEnv(scene="tiny", observations="all", time_limit_s=4.0)  # 16 steps


def test_records_episodes_with_provenance(tmp_path: Path, env: ExploreEnv) -> None:
    root = tmp_path / "ds"
    with DatasetRecorder(REPO, root) as rec:
        outcomes = [
            record_episode(env, ReactiveWanderer(), rec, s, PROV, progress=False) for s in (7, 8)
        ]
    assert [o.end for o in outcomes] == ["truncated", "truncated"]
    assert [o.episode_index for o in outcomes] == [0, 1]
    ds = load(root)
    assert ds.num_episodes == 2 and len(ds) == 32 and ds.fps == 4
    last = decode_frame(ds[15])
    assert last["done"].tolist() == [True] and last["truncated"].tolist() == [True]
    assert decode_frame(ds[14])["done"].tolist() == [False]
    text, core = parse_task(ds[0]["task"])
    assert text.startswith("Explore the unknown office floor") and core["seed"] == 7
    prov = episode_provenance(root)
    assert [p["seed"] for p in prov] == [7, 8]
    for p in prov:
        core = (p["scene"], p["expert"], p["augmentation"], p["end"])
        assert core == ("tiny", "reactive", "none", "truncated")
        assert len(p["spawn"]) == 4 and p["steps"] == 16 and 0 < p["final_coverage"] <= 1
    assert np.allclose(decode_frame(ds[16])["pose"], prov[1]["spawn"], atol=1e-4)
    assert not (root / "images").exists() and not (root / JOURNAL_DIR).exists()


@pytest.mark.parametrize(
    ("control", "end", "saved_frames"),
    [
        (EpisodeControl.SAVE, "saved", 5),
        (EpisodeControl.DISCARD, "discarded", 0),
        (EpisodeControl.QUIT, "quit", 0),
    ],
)
def test_pilot_control(tmp_path: Path, env: ExploreEnv, control, end, saved_frames) -> None:
    root = tmp_path / "ds"
    with DatasetRecorder(REPO, root) as rec:
        record_episode(env, ReactiveWanderer(), rec, 0, PROV, progress=False)
        outcome = record_episode(env, ScriptedControl(control, 5), rec, 1, PROV, progress=False)
        assert outcome.end == end and outcome.steps == 5
        assert rec.num_episodes == 1 + (saved_frames > 0)
    ds = load(root)
    assert len(ds) == 16 + saved_frames
    if saved_frames:
        last = decode_frame(ds[len(ds) - 1])
        assert last["done"].tolist() == [True] and last["truncated"].tolist() == [True]
    assert not (root / "images").exists()


def test_needs_every_observation(tmp_path: Path) -> None:
    with DatasetRecorder(REPO, tmp_path / "ds") as rec, pytest.raises(ValueError, match="all"):
        record_episode(ExploreEnv(scene="tiny"), ReactiveWanderer(), rec, 0, PROV)


def test_nothing_saved_leaves_nothing(tmp_path: Path, env: ExploreEnv) -> None:
    with DatasetRecorder(REPO, tmp_path / "ds") as rec:
        outcome = record_episode(env, ScriptedControl(EpisodeControl.QUIT, 2), rec, 0, PROV)
        assert outcome.end == "quit" and not outcome.saved
    assert list(tmp_path.iterdir()) == []  # neither the new dataset nor the lock file


def test_realtime_pilots_are_paced(tmp_path: Path, env: ExploreEnv) -> None:
    with DatasetRecorder(REPO, tmp_path / "ds") as rec:
        start = time.monotonic()
        pilot = ScriptedControl(EpisodeControl.SAVE, 3, realtime=True)
        record_episode(env, pilot, rec, 0, PROV, progress=False)
        assert time.monotonic() - start >= 0.5  # 3 steps at 4 Hz, the last one not waited
        assert rec.num_episodes == 1


def test_existing_dataset_needs_resume_and_same_features(
    tmp_path: Path, env: ExploreEnv, make_tiny_dataset: Callable[..., Path]
) -> None:
    root = tmp_path / "ds"
    with DatasetRecorder(REPO, root) as rec:
        record_episode(env, ReactiveWanderer(), rec, 0, PROV, progress=False)
    before = snapshot(tmp_path)
    with pytest.raises(RecorderError, match="resume=true"):
        DatasetRecorder(REPO, root)
    other = make_tiny_dataset("local/other", root=tmp_path / "other")
    before = snapshot(tmp_path)
    with pytest.raises(RecorderError, match="features differ.*nothing was changed"):
        DatasetRecorder("local/other", other, resume=True)
    assert snapshot(tmp_path) == before
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    with pytest.raises(RecorderError, match="holds no LeRobot dataset"):
        DatasetRecorder(REPO, junk, resume=True)
    with DatasetRecorder(REPO, root, resume=True) as rec:  # same features: appends
        record_episode(env, ReactiveWanderer(), rec, 1, PROV, progress=False)
        with pytest.raises(RecorderError, match="another process"):
            DatasetRecorder(REPO, root, resume=True)
    assert load(root).num_episodes == 2


def test_signals_are_deferred_during_a_commit() -> None:
    with pytest.raises(KeyboardInterrupt), _deferred_signals():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        reached = True  # the signal did not interrupt the block
    assert reached


_KILL_IN_COMMIT = """
import os, sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from uav_lerobot.data.recorder import DatasetRecorder, record_episode
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.reactive import ReactiveWanderer
env = ExploreEnv(scene="tiny", observations="all", time_limit_s=4.0)
with DatasetRecorder("local/recorder", sys.argv[1], resume=True) as rec:
    record_episode(env, ReactiveWanderer(), rec, 0, {}, progress=False)
    real_save = LeRobotDataset.save_episode
    def save_then_die(self, *a, **k):
        real_save(self, *a, **k)
        os.kill(os.getpid(), 9)  # after LeRobot rewrote info.json, before finalize()
    LeRobotDataset.save_episode = save_then_die
    record_episode(env, ReactiveWanderer(), rec, 1, {}, progress=False)
"""


@pytest.mark.slow
def test_kill_inside_a_commit_is_rolled_back(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    proc = subprocess.run(
        [sys.executable, "-c", _KILL_IN_COMMIT, str(root)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    assert (root / JOURNAL_DIR).is_dir()
    assert json.loads((root / "meta/info.json").read_text())["total_episodes"] == 2  # half done
    assert repair_dataset(root)
    assert not (root / JOURNAL_DIR).exists()
    ds = load(root)
    assert ds.num_episodes == 1 and len(ds) == 16
    assert [p["seed"] for p in episode_provenance(root)] == [0]
    env = ExploreEnv(scene="tiny", observations="all", time_limit_s=4.0)
    with DatasetRecorder(REPO, root, resume=True) as rec:
        record_episode(env, ReactiveWanderer(), rec, 1, PROV, progress=False)
    assert load(root).num_episodes == 2
    assert [p["seed"] for p in episode_provenance(root)] == [0, 1]


def test_batched_image_embedding_writes_what_lerobot_writes(tmp_path: Path) -> None:
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.features import dataset_features, frame_from_step

    env = ExploreEnv(scene="tiny", observations="all")
    obs, info = env.reset(seed=0)
    frames = []
    for _ in range(6):
        action = ReactiveWanderer().act(env, obs)
        next_obs, reward, _, _, next_info = env.step(action)
        frames.append(frame_from_step(obs, action, reward, False, False, info, task="t"))
        obs, info = next_obs, next_info
    plain = LeRobotDataset.create(REPO, 4, dataset_features(), tmp_path / "plain", use_videos=False)
    with DatasetRecorder(REPO, tmp_path / "ours") as rec:
        for frame in frames:
            plain.add_frame(dict(frame))
            rec.add_frame(dict(frame))
        plain.save_episode()
        plain.finalize()
        rec.save_episode({})
    data = "data/chunk-000/file-000.parquet"
    assert pq.read_table(tmp_path / "ours" / data).equals(pq.read_table(tmp_path / "plain" / data))
