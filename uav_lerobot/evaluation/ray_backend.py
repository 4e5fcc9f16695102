"""``uav-eval --backend=ray``: one Ray task per episode, on a Ray cluster or a Ray of this machine.

The driver (the ``uav-eval`` process) puts the run's settings into Ray's object store once and
submits one task per :class:`~uav_lerobot.evaluation.runner.EpisodeJob`. A task runs its job with
an :class:`~uav_lerobot.evaluation.runner.EpisodeWorker` kept per Ray worker process (envs and
checkpoints are built once per process, as in the local pool) and returns the episode's output;
the driver journals and writes the outputs as the local backend does, so the results are the
same. Checkpoint and floor-plan paths are made absolute before they are sent: they must name
the same files on every node (a shared filesystem, docs/scale_out.md). The connection is
:mod:`uav_lerobot.ray_cluster`'s; Ray is imported only when this backend is used
(``pip install 'uav-lerobot[ray]'``).
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path

from uav_lerobot.evaluation.runner import (
    EpisodeJob,
    EpisodeOutput,
    EpisodeWorker,
    Executor,
    RunSettings,
    one_torch_thread,
)
from uav_lerobot.ray_cluster import (
    EpisodeTaskError,
    RayArgs,
    cancel_unfinished,
    connected,
    node_ip,
    one_line,
    task_result,
)


def _absolute(settings: RunSettings) -> RunSettings:
    """``settings`` with checkpoint and floor-plan paths made absolute (the workers' working
    folder is not the driver's)."""
    policies = tuple(
        replace(p, path=str(Path(p.path).absolute())) if p.path else p for p in settings.policies
    )
    scene_files = tuple(
        (name, str(Path(given).absolute()) if given.endswith((".yaml", ".yml")) else given)
        for name, given in settings.scene_files
    )
    return replace(settings, policies=policies, scene_files=scene_files)


_CACHED: tuple[str, EpisodeWorker] | None = None


def _check_files(settings: RunSettings) -> None:
    """Raise :class:`EpisodeTaskError` when a checkpoint or floor-plan file of ``settings`` is
    not on this node."""
    paths = [p.path for p in settings.policies if p.path is not None]
    paths += [given for _, given in settings.scene_files if given.endswith((".yaml", ".yml"))]
    for path in paths:
        if not Path(path).exists():
            raise EpisodeTaskError(
                f"{path} does not exist on Ray node {node_ip()}: checkpoints and scene files "
                "must be at the same paths on every node (docs/scale_out.md)"
            )


def _worker(run: str, settings: RunSettings) -> EpisodeWorker:
    """This Ray worker process's episode worker for run ``run`` (a new run replaces it)."""
    global _CACHED
    if _CACHED is None or _CACHED[0] != run:
        if _CACHED is not None:
            _CACHED[1].close()
            _CACHED = None
        _check_files(settings)
        one_torch_thread(settings)
        _CACHED = (run, EpisodeWorker(settings))
    return _CACHED[1]


def run_episode_task(run: str, settings: RunSettings, job: EpisodeJob) -> EpisodeOutput:
    """The body of one Ray task: run ``job``; an error comes back as a one-line
    :class:`EpisodeTaskError` naming the job and the node."""
    try:
        return _worker(run, settings).run(job)
    except EpisodeTaskError:
        raise
    except Exception as e:
        spec = settings.policies[job.policy_index]
        where = f"{spec.name} on {job.scene} (start {job.start_index})"
        raise EpisodeTaskError(
            f"episode {where} failed on Ray node {node_ip()}: {one_line(e)}"
        ) from None


def execute_on_ray(
    settings: RunSettings, jobs: Sequence[EpisodeJob], ordered: bool
) -> Iterator[EpisodeOutput]:
    """The :data:`~uav_lerobot.evaluation.runner.Executor` on the Ray this process is connected
    to: submit every job as a task (1 CPU each; Ray retries a task whose node died) and yield
    the outputs as they come, or in job order; cancels what is left when closed."""
    import ray

    task = ray.remote(num_cpus=1)(run_episode_task)
    shared = ray.put(_absolute(settings))
    run = uuid.uuid4().hex
    pending = [task.remote(run, shared, job) for job in jobs]
    try:
        while pending:
            if ordered:
                ready, pending = pending[:1], pending[1:]
            else:
                ready, pending = ray.wait(pending, num_returns=1)
            yield task_result(ready[0])
    finally:
        cancel_unfinished(pending, force=True)


@contextlib.contextmanager
def ray_executor(args: RayArgs, local_cpus: int) -> Iterator[Executor]:
    """Connect (:func:`~uav_lerobot.ray_cluster.connect`), yield an executor running one Ray
    task per job, and disconnect at the end (a Ray started here stops)."""
    with connected(args, local_cpus):
        yield execute_on_ray
