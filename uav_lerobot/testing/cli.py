"""Running the project's console scripts from tests and checks."""

from __future__ import annotations

import re
import signal
import subprocess
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path


def run_cli(
    cmd: Sequence[str | Path],
    cwd: Path,
    timeout: float,
    env: Mapping[str, str] | None = None,
) -> str:
    """Run a CLI and return its stdout + stderr; fail (``AssertionError``) with the tail of
    its output if it exits non-zero."""
    args = [str(c) for c in cmd]
    proc = subprocess.run(
        args, cwd=cwd, env=None if env is None else dict(env), capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(args)} failed ({proc.returncode}):\n{log[-6000:]}"
    return log


def interrupt_when_running(cmd: Sequence[str | Path], total: int) -> tuple[int, str]:
    """Start a CLI, send it SIGINT once its progress bar shows a first finished item of
    ``total`` (``k/total`` with ``k >= 1`` on stderr, within 120 s), and return its exit status
    and stderr."""
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    stderr = bytearray()

    def read() -> None:
        assert proc.stderr is not None
        for chunk in iter(lambda: proc.stderr.read1(256), b""):
            stderr.extend(chunk)

    reader = threading.Thread(target=read)
    reader.start()
    started = re.compile(rb"[1-9]\d*/" + str(total).encode())
    deadline = time.monotonic() + 120
    while not started.search(stderr) and time.monotonic() < deadline:
        assert proc.poll() is None, stderr.decode(errors="replace")
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    reader.join(timeout=10)
    return proc.returncode, stderr.decode(errors="replace")
