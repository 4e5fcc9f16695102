"""The Ray cluster of ``--backend=ray`` (``uav-eval``, ``uav-record``, the lab's jobs): its flags,
their checks, joining it or starting a Ray of this machine alone (loopback only), and one-line
errors.

Ray is imported only inside the functions that need it, and only when that backend is used
(``pip install 'uav-lerobot[ray]'``); see docs/scale_out.md.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import socket
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

#: Where the episodes run: ``local`` (this machine's processes) or ``ray`` (a Ray cluster).
BACKENDS = ("local", "ray")


@dataclass
class RayArgs:
    """Where ``--backend=ray`` runs its tasks (docs/scale_out.md)."""

    # The Ray cluster to join: auto (the one this machine is part of, started by `ray start` or
    # `ray up`) or HOST:PORT of its head node (the GCS port, 6379 by default). Unset:
    # $RAY_ADDRESS (set by `ray job submit`), else a Ray started on this machine alone, with
    # --workers CPUs.
    address: str | None = None
    # Seconds to wait for the cluster to answer before giving up.
    connect_timeout_s: float = 15.0


class RayBackendError(RuntimeError):
    """The Ray cluster cannot be reached, or an episode failed on it (a one-line message)."""


class EpisodeTaskError(RuntimeError):
    """An episode that raised on a Ray worker: the episode, the node and the error, in one
    line."""


def one_line(error: BaseException) -> str:
    """``Type: first line of the message`` of ``error``."""
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}".rstrip(": ")


def ray_host_port(address: str) -> tuple[str, int]:
    """``(host, port)`` of a ``--ray.address`` other than ``auto``; ``ValueError`` if it is
    not ``HOST:PORT``."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--ray.address must be auto or HOST:PORT, got {address!r}")
    return host, int(port)


def check_backend(backend: str, args: RayArgs) -> None:
    """Check ``--backend`` and the ``--ray.*`` flags without connecting (``ValueError``, one
    line): a known backend, ``--ray.address`` only with ``ray``, a positive timeout, an address
    that is ``auto`` or ``HOST:PORT``, and Ray installed."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend != "ray":
        if args.address is not None:
            raise ValueError("--ray.address needs --backend=ray")
        return
    if not args.connect_timeout_s > 0:
        raise ValueError(f"--ray.connect_timeout_s must be > 0, got {args.connect_timeout_s}")
    if args.address not in (None, "auto"):
        ray_host_port(args.address)
    if importlib.util.find_spec("ray") is None:  # not imported here: see connect
        raise ValueError(
            "--backend=ray needs Ray, which is not installed: pip install 'uav-lerobot[ray]'"
        )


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
            f"cannot join the Ray cluster at {kwargs['address']}: {one_line(failure[0])}"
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
            host, port = ray_host_port(address)  # $RAY_ADDRESS was not checked with the flags
        except ValueError as e:
            raise RayBackendError(str(e)) from None
        try:
            socket.create_connection((host, port), timeout=args.connect_timeout_s).close()
        except OSError as e:
            raise RayBackendError(
                f"cannot reach the Ray cluster at {address}: {e.strerror or e}"
            ) from None
    _init_in_time(args.connect_timeout_s, address=address, logging_level=logging.WARNING)


@contextlib.contextmanager
def connected(args: RayArgs, local_cpus: int) -> Iterator[None]:
    """:func:`connect` on entry, ``ray.shutdown()`` at the end (a Ray started here stops)."""
    connect(args, local_cpus)
    try:
        yield
    finally:
        import ray

        ray.shutdown()


def node_ip() -> str:
    """The IP address of the Ray node this (worker) process runs on."""
    import ray

    return ray.util.get_node_ip_address()


def task_result(ref: Any) -> Any:
    """``ray.get(ref)``; a task that raised or was lost becomes a one-line
    :class:`RayBackendError` (the :class:`EpisodeTaskError` of the task when it raised one)."""
    import ray

    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as e:
        cause = getattr(e, "cause", None)
        raise RayBackendError(str(cause) if cause is not None else one_line(e)) from None
    except ray.exceptions.RayError as e:
        raise RayBackendError(f"a Ray task was lost: {one_line(e)}") from None


def cancel_unfinished(refs: Sequence[Any], force: bool = False) -> list[Any]:
    """Cancel the tasks of ``refs`` that have not finished; return them.

    A finished task is never cancelled: after a cancel of a task that had already failed,
    Ray 2.61's driver aborted the whole process (``task_manager.cc``: "Tried to complete task
    that was not pending")."""
    import ray

    if not refs:
        return []
    _, unfinished = ray.wait(list(refs), num_returns=len(refs), timeout=0)
    for ref in unfinished:
        ray.cancel(ref, force=force)
    return unfinished
