"""``uav-record --backend=ray``: episodes flown by Ray tasks, written by one writer.

Each task flies one episode of a scripted expert, with the seed the local recorder would give
that episode (so its frames are the local recording's), and returns its frames. The driver
(the ``uav-record`` process) is the only writer: it commits the episodes through its
:class:`~uav_lerobot.data.recorder.DatasetRecorder` in episode order, one commit each as the
local backend does, so ``kill -9`` of the driver loses no committed episode and ``--resume``
goes on. At most :func:`max_in_flight` tasks are submitted and not yet written, so frames do not
pile up in Ray's object store while an earlier episode is still flying. Ray runs a task again
when its worker or node dies (``max_retries``); a task whose episode raises ends the run with
one line. The connection is :mod:`uav_lerobot.ray_cluster`'s; Ray is imported only when this
backend is used.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from uav_lerobot.data.record_cli import (
    RecipeEntry,
    entry_env,
    entry_provenance,
    episode_seeds,
    make_pilot,
    recorded_seeds,
)
from uav_lerobot.data.recorder import (
    DEFAULT_TASK,
    DatasetRecorder,
    EpisodeOutcome,
    FlownEpisode,
    fly_episode,
)
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.ray_cluster import (
    EpisodeTaskError,
    cancel_unfinished,
    node_ip,
    one_line,
    task_result,
)

logger = logging.getLogger(__name__)

#: Times Ray runs a task again after its worker process or node died.
MAX_RETRIES = 3
#: Tasks in flight (submitted, not yet written) per CPU of the cluster.
IN_FLIGHT_PER_CPU = 2


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to fly: its entry (the scene a path every node can open), seed and
    starting provenance (from the entry as given, so the records equal the local ones)."""

    entry: RecipeEntry
    seed: int
    provenance: dict[str, Any]


@dataclass(frozen=True)
class TaskSettings:
    """What every task of a run shares (put into Ray's object store once)."""

    task: str
    shield: ShieldConfig | None


def _is_file_scene(scene: str) -> bool:
    return scene.endswith((".yaml", ".yml"))


def episode_tasks(
    entries: Sequence[RecipeEntry], recorder: DatasetRecorder, shield: ShieldConfig | None
) -> list[EpisodeTask]:
    """Every episode ``entries`` still need, in the order the local backend records them
    (seeds the dataset holds are skipped, as there); floor-plan paths made absolute."""
    tasks = []
    for entry in entries:
        prov = entry_provenance(entry, shield=shield)
        sent = entry
        if _is_file_scene(entry.scene):
            sent = replace(entry, scene=str(Path(entry.scene).absolute()))
        for seed in episode_seeds(entry, recorded_seeds(recorder, prov)):
            tasks.append(EpisodeTask(sent, seed, prov))
    return tasks


_CACHED: tuple[tuple[Any, ...], gym.Env] | None = None


def _env(entry: RecipeEntry, shield: ShieldConfig | None) -> gym.Env:
    """This Ray worker process's env for ``entry`` (kept while the next task's entry is the
    same, as the local backend keeps one per entry)."""
    global _CACHED
    key = (entry.scene, entry.controller, entry.spawn, entry.time_limit_s, shield)
    if _CACHED is None or _CACHED[0] != key:
        if _CACHED is not None:
            _CACHED[1].close()
            _CACHED = None
        if _is_file_scene(entry.scene) and not Path(entry.scene).exists():
            raise EpisodeTaskError(
                f"{entry.scene} does not exist on Ray node {node_ip()}: scene files must be "
                "at the same paths on every node (docs/scale_out.md)"
            )
        _CACHED = (key, entry_env(entry, shield))
    return _CACHED[1]


def fly_task(settings: TaskSettings, job: EpisodeTask) -> tuple[FlownEpisode, list[dict[str, Any]]]:
    """The body of one Ray task: fly ``job``'s episode and return it with its frames; an
    error comes back as a one-line :class:`~uav_lerobot.ray_cluster.EpisodeTaskError` naming
    the episode and the node."""
    entry = job.entry
    try:
        env = _env(entry, settings.shield)
        pilot = make_pilot(entry.expert, entry.mode, job.seed)
        frames: list[dict[str, Any]] = []
        try:
            flown = fly_episode(
                env, pilot, job.seed, job.provenance, frames.append, settings.task, progress=False
            )
        finally:
            pilot.close()
        return flown, frames
    except EpisodeTaskError:
        raise
    except Exception as e:
        raise EpisodeTaskError(
            f"episode seed={job.seed} of {entry.expert} on {entry.scene} failed on Ray node "
            f"{node_ip()}: {one_line(e)}"
        ) from None


def max_in_flight() -> int:
    """The bound on tasks submitted and not yet written: :data:`IN_FLIGHT_PER_CPU` per CPU of
    the cluster now (read again as nodes join)."""
    import ray

    return IN_FLIGHT_PER_CPU * max(1, int(ray.cluster_resources().get("CPU", 1)))


def _write(recorder: DatasetRecorder, ref: Any) -> EpisodeOutcome:
    """Fetch one task's episode and commit it (the local backend's commit)."""
    flown, frames = task_result(ref)
    for frame in frames:
        recorder.add_frame(frame)
    index = recorder.save_episode(flown.record)
    logger.info(
        "episode %d: %s after %d steps, coverage %.1f%%",
        index,
        flown.end,
        flown.steps,
        100 * flown.coverage,
    )
    return EpisodeOutcome(flown.end, flown.steps, flown.coverage, flown.seed, index)


def record_entries_on_ray(
    entries: Sequence[RecipeEntry],
    recorder: DatasetRecorder,
    task: str = DEFAULT_TASK,
    progress: bool = True,
    shield: ShieldConfig | None = None,
) -> list[EpisodeOutcome]:
    """Record every entry (scripted experts) into ``recorder``'s dataset with one Ray task
    per episode on the Ray this process is connected to; the episodes are committed in the
    local backend's order and equal its episodes for seeded entries. Raises
    :class:`~uav_lerobot.ray_cluster.RayBackendError` (one line) when a task fails; what was
    committed stays. The tasks not yet written are cancelled when this returns or raises."""
    import ray

    jobs = episode_tasks(entries, recorder, shield)
    remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(fly_task)
    shared = ray.put(TaskSettings(task, shield))
    pending: deque[Any] = deque()
    outcomes: list[EpisodeOutcome] = []
    bar = tqdm(total=len(jobs), desc="episodes", unit="episode", disable=not progress)
    try:
        for job in jobs:
            pending.append(remote.remote(shared, job))
            while len(pending) >= max_in_flight():
                outcomes.append(_write(recorder, pending.popleft()))
                bar.update(1)
        while pending:
            outcomes.append(_write(recorder, pending.popleft()))
            bar.update(1)
    finally:
        bar.close()
        cancel_unfinished(list(pending), force=True)
    return outcomes
