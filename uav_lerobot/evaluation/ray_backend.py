"""``uav-eval --backend=ray``: one Ray task per episode, on a Ray cluster or a Ray of this machine.

The driver (the ``uav-eval`` process) puts the run's settings into Ray's object store once and
submits one task per :class:`~uav_lerobot.evaluation.runner.EpisodeJob`. A task runs its job with
an :class:`~uav_lerobot.evaluation.runner.EpisodeWorker` kept per Ray worker process (envs and
checkpoints are built once per process, as in the local pool) and returns the episode's output;
the driver journals and writes the outputs as the local backend does, so the results are the
same. Checkpoint and floor-plan paths are made absolute before they are sent: they must name
the same files on every node (a shared filesystem, docs/scale_out.md). Ray is imported only here,
and only when this backend is used (``pip install 'uav-lerobot[ray]'``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from uav_lerobot.evaluation.config import RayArgs, ray_host_port
from uav_lerobot.evaluation.runner import (
    EpisodeJob,
    EpisodeOutput,
    EpisodeWorker,
    Executor,
    RunSettings,
    one_torch_thread,
)


class RayBackendError(RuntimeError):
    """The Ray cluster cannot be reached, or an episode failed on it (a one-line message)."""


class EpisodeTaskError(RuntimeError):
    """An episode that raised on a Ray worker: the job, the node and the error, in one line."""


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}".rstrip(": ")


def cluster_address(args: RayArgs) -> str | None:
    """The cluster ``--backend=ray`` joins: ``--ray.address``, else ``$RAY_ADDRESS`` (which
    ``ray job submit`` sets); None: a Ray of this machine alone."""
    return args.address or os.environ.get("RAY_ADDRESS") or None


def _init_in_time(timeout_s: float, **kwargs: Any) -> None:
    """``ray.init(**kwargs)`` within ``timeout_s``: joining an address that listens but never
    answers as a Ray cluster would wait for minutes (the thread is left behind; the process
    ends with the error)."""
    import ray

    failure: list[BaseException] = []

    def connect() -> None:
        try:
            ray.init(**kwargs)
        except Exception as e:
            failure.append(e)

    # ray.init warns that it cannot set a SIGTERM handler off the main thread: expected here.
    logging.getLogger("ray._private.worker").setLevel(logging.ERROR)
    thread = threading.Thread(target=connect, name="ray-connect", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise RayBackendError(
            f"no Ray cluster answered at {kwargs['address']} within {timeout_s:g} s "
            "(--ray.connect_timeout_s)"
        )
    if failure:
        raise RayBackendError(
            f"cannot join the Ray cluster at {kwargs['address']}: {_one_line(failure[0])}"
        )


def connect(args: RayArgs, local_cpus: int) -> None:
    """Join the cluster at ``args.address`` (else at ``$RAY_ADDRESS``, which ``ray job submit``
    sets) or, when neither is set, start a Ray on this machine with ``local_cpus`` CPUs that
    listens on loopback only. Usage statistics stay off unless ``RAY_USAGE_STATS_ENABLED`` says
    otherwise. Raises :class:`RayBackendError` (one line) when the cluster cannot be reached
    within ``args.connect_timeout_s``."""
    address = cluster_address(args)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if address is None:
        # Read when ray is imported: a one-machine Ray binds and advertises 127.0.0.1 only.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    import ray

    if address is None:
        ray.init(num_cpus=local_cpus, include_dashboard=False, logging_level=logging.WARNING)
        return
    if address != "auto":
        try:
            host, port = ray_host_port(address)  # $RAY_ADDRESS was not checked by the plan
        except ValueError as e:
            raise RayBackendError(str(e)) from None
        try:
            socket.create_connection((host, port), timeout=args.connect_timeout_s).close()
        except OSError as e:
            raise RayBackendError(
                f"cannot reach the Ray cluster at {address}: {e.strerror or e}"
            ) from None
    _init_in_time(args.connect_timeout_s, address=address, logging_level=logging.WARNING)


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


def _node() -> str:
    import ray

    return ray.util.get_node_ip_address()


def _check_files(settings: RunSettings) -> None:
    """Raise :class:`EpisodeTaskError` when a checkpoint or floor-plan file of ``settings`` is
    not on this node."""
    paths = [p.path for p in settings.policies if p.path is not None]
    paths += [given for _, given in settings.scene_files if given.endswith((".yaml", ".yml"))]
    for path in paths:
        if not Path(path).exists():
            raise EpisodeTaskError(
                f"{path} does not exist on Ray node {_node()}: checkpoints and scene files "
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
            f"episode {where} failed on Ray node {_node()}: {_one_line(e)}"
        ) from None


def _result(ref: Any) -> EpisodeOutput:
    import ray

    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as e:
        cause = getattr(e, "cause", None)
        raise RayBackendError(str(cause) if cause is not None else _one_line(e)) from None
    except ray.exceptions.RayError as e:
        raise RayBackendError(f"a Ray task was lost: {_one_line(e)}") from None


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
            yield _result(ready[0])
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


@contextlib.contextmanager
def ray_executor(args: RayArgs, local_cpus: int) -> Iterator[Executor]:
    """Connect (:func:`connect`), yield an executor running one Ray task per job, and
    disconnect at the end (a Ray started here stops)."""
    connect(args, local_cpus)
    try:
        yield execute_on_ray
    finally:
        import ray

        ray.shutdown()
