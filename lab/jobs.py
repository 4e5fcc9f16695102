"""Independent CLI jobs, run one after another here or as one Ray task each (``--backend=ray``).

A :class:`Job` is one command line with its log file and done marker. :func:`run_jobs` skips
the jobs whose marker exists (so an interrupted list goes on where it stopped), runs the others
and writes each one's marker when it succeeds: on the local backend one after another in this
process's order, on Ray (this process connected by :func:`on_backend`) all submitted at once,
each a task asking for ``Job.cpus`` CPUs. A job that fails ends the run with one line naming
its log. Ctrl-C or SIGTERM stops the running commands (SIGTERM to each one's process group,
then SIGKILL) and cancels the tasks not yet started. Ray does not run a lost job again: its
command was made for the outputs as they were when it was submitted, so the same driver
command goes on instead.

On a cluster the commands write their outputs, logs and markers on the node that runs them,
at the paths the driver gave: those must be on a filesystem every node shares at the same path
(docs/scale_out.md); a task that cannot write its log folder fails in one line naming its node.
Ray is imported only when that backend is used.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from uav_lerobot.ray_cluster import (
    RayArgs,
    RayBackendError,
    cancel_unfinished,
    connected,
    node_ip,
    one_line,
    task_result,
)

#: Torch threads of each tool: lerobot-train's update must not fight its DataLoader workers
#: for the cores (0.23 s vs 0.99 s per BC step under load, docs/bc_policy.md).
TOOL_THREADS: Mapping[str, str] = {"lerobot-train": "1", "lerobot-eval": "1"}
#: Seconds a stopped command has to end after SIGTERM before its process group is killed.
STOP_GRACE_S = 10.0
#: Seconds of each wait for a command to end (see :func:`_wait`).
WAIT_SLICE_S = 0.2


class JobError(RuntimeError):
    """A job that failed (its tool, exit status and log, in one line)."""


@dataclass(frozen=True)
class Job:
    """One CLI run: its command line, the log its output is appended to, the marker written
    when it succeeds (None: the caller decides what is done) and the CPUs its task asks for."""

    cmd: tuple[str, ...]
    log: Path
    marker: Path | None = None
    cpus: int = 1

    @property
    def tool(self) -> str:
        """The program's name (the script's for ``python script.py``)."""
        first = Path(self.cmd[0]).name
        script = len(self.cmd) > 1 and not self.cmd[1].startswith("-")
        return Path(self.cmd[1]).name if first.startswith("python") and script else first

    @property
    def env(self) -> dict[str, str]:
        """The variables set for this job on top of the environment (:data:`TOOL_THREADS`)."""
        threads = TOOL_THREADS.get(self.tool)
        return {"OMP_NUM_THREADS": threads} if threads else {}

    @property
    def shown(self) -> str:
        """The command as printed before it runs (``$ VAR=value cmd ...``)."""
        return "$ " + " ".join([*(f"{k}={v}" for k, v in self.env.items()), *self.cmd])

    @classmethod
    def of(cls, cmd: Sequence[object], log: Path, marker: Path | None = None, cpus: int = 1) -> Job:
        """The job of ``cmd`` (paths and numbers made text)."""
        return cls(tuple(str(c) for c in cmd), log, marker, cpus)

    @property
    def done(self) -> bool:
        """Whether its marker exists."""
        return self.marker is not None and self.marker.exists()


def run_command(job: Job) -> None:
    """Run ``job``'s command, its output appended to its log after the shown command; raise
    :class:`JobError` (one line) if it fails. Interrupted (Ctrl-C, SIGTERM turned into an
    exception, a Ray cancel), the command's process group gets SIGTERM (SIGINT may be ignored
    in a Ray worker's children), then SIGKILL after :data:`STOP_GRACE_S`, and the interruption
    goes on: the tools resume from what they saved (a journal, a checkpoint, committed
    episodes)."""
    job.log.parent.mkdir(parents=True, exist_ok=True)
    with job.log.open("a") as log:
        log.write(job.shown + "\n")
        log.flush()
        proc = subprocess.Popen(
            job.cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, **job.env},
            start_new_session=True,  # its own group: the stop below reaches its workers too
        )
        try:
            code = _wait(proc)
        except BaseException:
            _stop(proc)
            raise
    if code != 0:
        raise JobError(f"{job.tool} failed (exit {code}); log {job.log}")


def _wait(proc: subprocess.Popen[bytes]) -> int:
    """``proc``'s exit status, waited for in short slices: a Ray cancel raises its
    KeyboardInterrupt in this thread only between them."""
    while True:
        try:
            return proc.wait(WAIT_SLICE_S)
        except subprocess.TimeoutExpired:
            continue


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to ``proc``'s process group, SIGKILL if it has not ended in time."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _mark(job: Job) -> None:
    if job.marker is not None:
        job.marker.parent.mkdir(parents=True, exist_ok=True)
        job.marker.write_text(time.strftime("%Y-%m-%dT%H:%M:%S%z") + "\n")


def run_jobs(jobs: Sequence[Job], backend: str = "local") -> int:
    """Run every job of ``jobs`` whose marker does not exist, each printed first: ``local``,
    one after another; ``ray``, all at once as Ray tasks on the Ray this process is connected
    to. Writes each marker when its job succeeds; raises :class:`JobError` (one line) at the
    first failure, the jobs still queued or running stopped. Returns how many ran."""
    todo = [j for j in jobs if not j.done]
    with _sigterm_unwinds():
        if backend == "ray":
            _run_on_ray(todo)
            return len(todo)
        for j in todo:
            print(j.shown, flush=True)
            run_command(j)
            _mark(j)
    return len(todo)


@contextlib.contextmanager
def _sigterm_unwinds() -> Iterator[None]:
    """SIGTERM raises ``SystemExit(143)`` while the block runs (in the main thread), so the
    running commands are stopped and the Ray tasks cancelled on the way out, as on Ctrl-C."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def job_task(job: Job) -> None:
    """The body of one Ray task: check that this node can write ``job``'s log folder, then run
    it; a failure comes back as one line naming the node."""
    folder = job.log.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as e:
        raise JobError(
            f"{folder} is not writable on Ray node {node_ip()} ({e.strerror or one_line(e)}): "
            "job outputs must be on a filesystem every node shares at the same path "
            "(docs/scale_out.md)"
        ) from None
    try:
        run_command(job)
    except JobError as e:
        raise JobError(f"{e} (on Ray node {node_ip()})") from None


def _run_on_ray(jobs: Sequence[Job]) -> None:
    import ray

    task = ray.remote(max_retries=0)(job_task)
    most = max(1, int(ray.cluster_resources().get("CPU", 1)))  # a bigger ask would never start
    pending = {}
    for j in jobs:
        print(j.shown, flush=True)
        pending[task.options(num_cpus=min(j.cpus, most)).remote(j)] = j
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(ready[0])
            try:
                task_result(ready[0])
            except RayBackendError as e:  # the job's own one line, or a lost task's
                raise JobError(str(e)) from None
            _mark(job)
    finally:
        # A running job gets KeyboardInterrupt and stops its command.
        if stopped := cancel_unfinished(list(pending)):
            ray.wait(stopped, num_returns=len(stopped), timeout=STOP_GRACE_S + 5)


@contextlib.contextmanager
def on_backend(backend: str, args: RayArgs, local_cpus: int) -> Iterator[None]:
    """Nothing for ``local``; for ``ray``, connected to the cluster of ``args`` (else a Ray of
    this machine with ``local_cpus`` CPUs, loopback only) while the block runs."""
    if backend != "ray":
        yield
        return
    with connected(args, local_cpus):
        yield


def driver_flags(backend: str) -> list[str]:
    """The flags that make a tool which is itself a Ray driver (``lab/sweep_shield.py``) run
    its tasks on the Ray this process is connected to (none for ``local``)."""
    if backend != "ray":
        return []
    import ray

    return ["--backend=ray", f"--ray.address={ray.get_runtime_context().gcs_address}"]
