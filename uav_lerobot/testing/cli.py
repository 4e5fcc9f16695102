"""Running the project's console scripts from tests and checks."""

from __future__ import annotations

import subprocess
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
