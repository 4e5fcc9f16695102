"""Record pilot episodes on ``ExploreEnv(observations="all")`` into a crash-safe LeRobotDataset.

Crash safety (LeRobot alone leaves an unreadable dataset when the writer dies before
``finalize()``): every saved episode is *committed*: ``save_episode()`` + ``finalize()``, then the
dataset is reopened with ``LeRobotDataset.resume`` for the next one. Between commits every file
on disk is complete, so ``kill -9`` or Ctrl-C during an episode loses only that episode.

A commit itself is a short transaction guarded by a journal (``<root>/.uav_commit/``): the
metadata files LeRobot rewrites in place (``info.json``, ``stats.json``, ``tasks.parquet``, the
provenance sidecar) are backed up and the existing parquet files listed before LeRobot writes;
the journal is removed once the commit is complete. A process killed inside a commit leaves the
journal behind, and opening the dataset again (``uav-record --resume=true`` or
:func:`repair_dataset`) rolls it back to the last complete episode. SIGINT/SIGTERM are deferred
until a commit ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import shutil
import signal
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from uav_lerobot.data.features import dataset_features, frame_from_step, schema_differences
from uav_lerobot.data.provenance import (
    PROVENANCE_FILE,
    provenance_task,
    read_sidecar,
    write_sidecar,
)
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.observations import ALL_KEYS
from uav_lerobot.experts.base import EpisodeControl, Pilot

if TYPE_CHECKING:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    import datasets

logger = logging.getLogger(__name__)

FPS = 4
DEFAULT_TASK = "Explore the unknown office floor and cover at least 80% of it."
JOURNAL_DIR = ".uav_commit"
_JOURNAL_MARKER = "COMMITTING"
_JOURNAL_FILES = "files.json"
#: Files LeRobot rewrites in place during a commit (everything else it writes is a new file).
_REWRITTEN = ("meta/info.json", "meta/stats.json", "meta/tasks.parquet", PROVENANCE_FILE)
#: Folders whose parquet files a commit adds.
_APPENDED = ("data", "meta/episodes")


class RecorderError(Exception):
    """Recording cannot start or go on; ``str(err)`` is a one-line message for the user."""


def default_root(repo_id: str) -> Path:
    """Where LeRobot keeps ``repo_id`` locally: ``$HF_LEROBOT_HOME/<repo_id>``."""
    from lerobot.utils.constants import HF_LEROBOT_HOME

    return Path(HF_LEROBOT_HOME) / repo_id


def _files_under(root: Path, folders: tuple[str, ...]) -> list[str]:
    return sorted(
        str(p.relative_to(root)) for f in folders for p in (root / f).rglob("*") if p.is_file()
    )


def repair_dataset(root: str | Path) -> bool:
    """Roll back a commit interrupted by a crash (see the module docstring); True if it did.

    Also removes LeRobot's staging images of an unfinished episode (``<root>/images``). Safe to
    call on any dataset directory; only a recorder's leftovers are touched."""
    root = Path(root)
    journal = root / JOURNAL_DIR
    rolled_back = False
    if (journal / _JOURNAL_MARKER).is_file():
        before = set(json.loads((journal / _JOURNAL_FILES).read_text()))
        for rel in _files_under(root, _APPENDED):
            if rel not in before:
                (root / rel).unlink()
        for rel in _REWRITTEN:
            backup, target = journal / rel, root / rel
            if backup.is_file():
                tmp = target.with_name(target.name + ".restore")
                shutil.copyfile(backup, tmp)
                os.replace(tmp, target)
            elif target.is_file():
                target.unlink()
        rolled_back = True
        logger.warning("rolled back an interrupted commit in %s", root)
    shutil.rmtree(journal, ignore_errors=True)
    shutil.rmtree(root / "images", ignore_errors=True)
    (root / f"{PROVENANCE_FILE}.tmp").unlink(missing_ok=True)
    return rolled_back


@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM until the block ends, then deliver them (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, _frame: received.append(signum)) for s in sigs}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if received:
            signal.raise_signal(received[0])


def embed_images_batched(dataset: datasets.Dataset) -> datasets.Dataset:
    """LeRobot's ``io_utils.embed_images`` (image files -> bytes in the table), over 1000-row
    batches instead of row by row: the same table, about 3x faster with this schema."""
    from datasets.table import embed_table_storage

    fmt = dataset.format
    dataset = dataset.with_format("arrow").map(embed_table_storage, batched=True, batch_size=1000)
    return dataset.with_format(**fmt)


@contextlib.contextmanager
def batched_image_embedding() -> Iterator[None]:
    """Within the block, LeRobot's episode writer embeds images with
    :func:`embed_images_batched` (left alone if something else already replaced it)."""
    from lerobot.datasets import dataset_writer, io_utils

    if dataset_writer.embed_images is not io_utils.embed_images:
        yield
        return
    dataset_writer.embed_images = embed_images_batched
    try:
        yield
    finally:
        dataset_writer.embed_images = io_utils.embed_images


class DatasetRecorder:
    """A LeRobotDataset writer that commits each episode (see the module docstring).

    Args:
        repo_id: the dataset's id (``local/uav_expert``...).
        root: its directory; default ``$HF_LEROBOT_HOME/<repo_id>``.
        resume: append to an existing dataset (created if missing). Without it an existing
            dataset is an error. Either way an existing dataset must have this recorder's
            features and fps, else :class:`RecorderError` is raised and nothing is changed.

    Use it as a context manager, or call :meth:`close`: an unsaved episode is dropped.
    """

    def __init__(
        self,
        repo_id: str,
        root: str | Path | None = None,
        resume: bool = False,
    ) -> None:
        self.repo_id = repo_id
        self.root = Path(root) if root is not None else default_root(repo_id)
        exists = self._check_existing(resume)
        self._created = not exists
        self._lock_path = self.root.parent / f".{self.root.name}.uav-record.lock"
        self._lock = self._acquire_lock()
        self._ds: LeRobotDataset | None = None  # reopened (LeRobotDataset.resume) on demand
        self._pending = 0
        self._num_episodes = 0
        try:
            if exists:
                repair_dataset(self.root)
            else:
                self._create()
        except BaseException:
            self.close()
            raise
        self._sidecar = read_sidecar(self.root)
        self._num_episodes = self._read_num_episodes()

    # ---------------------------------------------------------------- opening
    def _check_existing(self, resume: bool) -> bool:
        """Validate an existing dataset without changing anything; True if there is one."""
        root = self.root
        if not root.exists():
            return False
        if not root.is_dir():
            raise RecorderError(f"{root} exists and is not a directory")
        journal_info = root / JOURNAL_DIR / "meta/info.json"
        committing = (root / JOURNAL_DIR / _JOURNAL_MARKER).is_file()
        info_path = (
            journal_info if committing and journal_info.is_file() else root / "meta/info.json"
        )
        if not info_path.is_file():
            if any(root.iterdir()):
                raise RecorderError(
                    f"{root} is not empty and holds no LeRobot dataset (no meta/info.json); "
                    "choose another --root"
                )
            return False
        if not resume:
            raise RecorderError(
                f"a dataset already exists at {root}: pass --resume=true to append to it, "
                "or choose another --repo-id/--root"
            )
        info = json.loads(info_path.read_text())
        problems = schema_differences(info.get("features", {}))
        if info.get("fps") != FPS:
            problems.insert(0, f"fps: dataset has {info.get('fps')}, this recorder writes {FPS}")
        if problems:
            raise RecorderError(
                f"cannot append to {root}: its features differ from this recorder's "
                f"({'; '.join(problems[:3])}{'; ...' if len(problems) > 3 else ''}); "
                "nothing was changed. Record into a new --repo-id/--root."
            )
        return True

    def _acquire_lock(self) -> int:
        self._lock_path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self._lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RecorderError(f"{self.root} is being recorded by another process") from None
        return fd

    def _create(self) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if self.root.is_dir():
            self.root.rmdir()  # an empty directory: LeRobot insists on creating it
        self._ds = LeRobotDataset.create(
            self.repo_id,
            fps=FPS,
            features=dataset_features(),
            root=self.root,
            use_videos=False,
            video_backend="pyav",
        )

    def _read_num_episodes(self) -> int:
        return int(json.loads((self.root / "meta/info.json").read_text())["total_episodes"])

    # ---------------------------------------------------------------- writing
    @property
    def num_episodes(self) -> int:
        """Episodes committed so far (all of them loadable)."""
        return self._num_episodes

    @property
    def provenance(self) -> dict[int, dict[str, Any]]:
        """The sidecar's provenance records of the committed episodes, by episode index."""
        return dict(self._sidecar)

    def _writer(self) -> LeRobotDataset:
        if self._ds is None:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            self._ds = LeRobotDataset.resume(
                self.repo_id,
                root=self.root,
                video_backend="pyav",
            )
        return self._ds

    def add_frame(self, frame: dict[str, Any]) -> None:
        """Buffer one frame (a :func:`~uav_lerobot.data.features.frame_from_step` dict)."""
        self._writer().add_frame(frame)
        self._pending += 1

    def save_episode(self, record: Mapping[str, Any]) -> int:
        """Commit the buffered frames as the next episode; ``record`` goes to the provenance
        sidecar. Returns the episode index."""
        if self._pending == 0:
            raise ValueError("no frames to save")
        ds = self._writer()
        index = self._num_episodes
        journal = self.root / JOURNAL_DIR
        with _deferred_signals():
            shutil.rmtree(journal, ignore_errors=True)
            for rel in _REWRITTEN:
                if (self.root / rel).is_file():
                    (journal / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(self.root / rel, journal / rel)
            journal.mkdir(exist_ok=True)
            (journal / _JOURNAL_FILES).write_text(json.dumps(_files_under(self.root, _APPENDED)))
            (journal / f"{_JOURNAL_MARKER}.tmp").write_text(str(index))
            os.replace(journal / f"{_JOURNAL_MARKER}.tmp", journal / _JOURNAL_MARKER)

            from lerobot.utils.utils import SuppressProgressBars

            with SuppressProgressBars(), batched_image_embedding():
                ds.save_episode()
            ds.finalize()
            self._sidecar[index] = dict(record)
            write_sidecar(self.root, self._sidecar)

            (journal / _JOURNAL_MARKER).unlink()  # the commit point
            shutil.rmtree(journal)
        self._ds = None
        self._pending = 0
        self._num_episodes = index + 1
        return index

    def discard_episode(self) -> None:
        """Drop the buffered frames (and their staging images)."""
        if self._ds is not None and self._pending:
            self._ds.clear_episode_buffer()
        self._pending = 0

    def close(self) -> None:
        """Drop an unsaved episode, close LeRobot's writer and release the dataset (a dataset
        this recorder created but saved nothing into is removed)."""
        if self._lock < 0:
            return
        try:
            self.discard_episode()
            if self._ds is not None:
                self._ds.finalize()
                self._ds = None
            if self._created and self._num_episodes == 0:
                shutil.rmtree(self.root, ignore_errors=True)
            else:
                repair_dataset(self.root)  # a failed commit, staging images
        finally:
            with contextlib.suppress(OSError):
                self._lock_path.unlink()
            os.close(self._lock)
            self._lock = -1

    def __enter__(self) -> DatasetRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -------------------------------------------------------------------- episodes
@dataclass(frozen=True)
class EpisodeOutcome:
    """How one recorded episode ended.

    ``end`` is ``terminated`` (collision or coverage reached), ``truncated`` (time limit),
    ``saved`` (the pilot's SAVE), ``discarded`` (the pilot's DISCARD) or ``quit``."""

    end: str
    steps: int
    coverage: float
    seed: int
    episode_index: int | None

    @property
    def saved(self) -> bool:
        """Whether the episode went into the dataset."""
        return self.episode_index is not None


@dataclass(frozen=True)
class FlownEpisode:
    """One episode flown for recording: how it ended and, unless it was dropped, its
    provenance record (``record`` is None after DISCARD or QUIT)."""

    end: str
    steps: int
    coverage: float
    seed: int
    record: dict[str, Any] | None


def fly_episode(
    env: ExploreEnv | gym.Wrapper,
    pilot: Pilot,
    seed: int,
    provenance: Mapping[str, Any],
    add_frame: Callable[[dict[str, Any]], None],
    task: str = DEFAULT_TASK,
    progress: bool = True,
    label: str = "episode",
) -> FlownEpisode:
    """Fly one episode with ``pilot`` on ``env`` (an ``ExploreEnv(observations="all")``, or
    that env inside wrappers such as the footprint shield's), handing every frame (a
    :func:`~uav_lerobot.data.features.frame_from_step` dict) to ``add_frame`` as it is flown.

    The env is reset with ``seed``; ``provenance`` (scene, expert, mode, controller,
    augmentation...) is completed with the seed and the spawn pose and written into each
    frame's task string. The recorded action is the pilot's ``label`` when it has one (a
    DAgger pilot flies one policy and labels with the expert), else the flown action (after
    the shield, when ``env`` has one: its ``info["executed_action"]``). The pilot's DISCARD
    and QUIT end the episode without a record; an episode that terminates, is truncated or
    is SAVEd gets one. Real-time pilots are paced to the env's policy rate (4 Hz); the
    progress bar is named ``label``.
    """
    base = env.unwrapped
    if not isinstance(base, ExploreEnv) or set(base.observation_keys) != set(ALL_KEYS):
        raise ValueError("recording needs every observation: ExploreEnv(observations='all')")
    obs, info = env.reset(seed=seed)
    pilot.reset(base)
    x, y, z, yaw = (round(float(v), 4) for v in info["pose"])
    prov = {**provenance, "seed": seed, "spawn": [x, y, z, yaw], "scene": info["scene"]}
    episode_task = provenance_task(task, prov)
    dt = base.clock.policy_dt
    max_steps = int(round(base.time_limit_s / dt))
    bar = tqdm(
        total=max_steps,
        desc=f"{label} {info['scene']} seed={seed}",
        unit="step",
        disable=not progress,
        leave=True,
    )
    steps, end, coverage = 0, "", float(info["coverage"])
    started = datetime.now(UTC)
    try:
        while not end:
            tick = time.monotonic()
            action = np.asarray(pilot.act(base, obs), dtype=np.float32)
            next_obs, reward, terminated, truncated, next_info = env.step(action)
            label_action = getattr(pilot, "label", None)  # DAgger: the expert's, not the flown
            flown = next_info.get("executed_action", action)
            recorded = np.asarray(flown if label_action is None else label_action, np.float32)
            control = pilot.control()
            steps += 1
            coverage = float(next_info["coverage"])
            if control in (EpisodeControl.DISCARD, EpisodeControl.QUIT):
                end = "discarded" if control is EpisodeControl.DISCARD else "quit"
                break
            if terminated:
                end = "terminated"
            elif truncated or control is EpisodeControl.SAVE:
                end = "truncated" if truncated else "saved"
            frame = frame_from_step(
                obs,
                recorded,
                reward,
                done=bool(end),
                success=bool(next_info["is_success"]),
                info=info,
                truncated=end in ("truncated", "saved"),
                task=episode_task,
            )
            add_frame(frame)
            bar.update(1)
            bar.set_postfix(coverage=f"{coverage:.1%}", refresh=False)
            obs, info = next_obs, next_info
            if pilot.realtime:
                time.sleep(max(0.0, dt - (time.monotonic() - tick)))
    finally:
        bar.close()
    if end in ("discarded", "quit"):
        return FlownEpisode(end, steps, coverage, seed, None)
    record = {
        **prov,
        "steps": steps,
        "final_coverage": round(coverage, 6),
        "end": end,
        "success": bool(next_info["is_success"]),
        "collided": bool(next_info["collided"]),
        "rooms_entered": int(next_info["rooms_entered"]),
        "pilot": getattr(pilot, "kind", type(pilot).__name__),
        **({"learner_steps": pilot.learner_steps} if hasattr(pilot, "learner_steps") else {}),
        "started_at": started.isoformat(timespec="seconds"),
        "versions": _versions(),
    }
    return FlownEpisode(end, steps, coverage, seed, record)


def record_episode(
    env: ExploreEnv | gym.Wrapper,
    pilot: Pilot,
    recorder: DatasetRecorder,
    seed: int,
    provenance: Mapping[str, Any],
    task: str = DEFAULT_TASK,
    progress: bool = True,
) -> EpisodeOutcome:
    """Fly one episode (:func:`fly_episode`) straight into ``recorder`` and commit it; the
    record goes to the provenance sidecar. An episode without a record (DISCARD, QUIT) or
    one that raises is dropped (the caller stops after QUIT)."""
    try:
        flown = fly_episode(
            env,
            pilot,
            seed,
            provenance,
            recorder.add_frame,
            task,
            progress,
            label=f"episode {recorder.num_episodes}",
        )
    except BaseException:
        recorder.discard_episode()
        raise
    if flown.record is None:
        recorder.discard_episode()
        return EpisodeOutcome(flown.end, flown.steps, flown.coverage, seed, None)
    index = recorder.save_episode(flown.record)
    return EpisodeOutcome(flown.end, flown.steps, flown.coverage, seed, index)


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("uav-lerobot", "lerobot", "mujoco"):
        with contextlib.suppress(PackageNotFoundError):
            out[dist] = version(dist)
    return out
