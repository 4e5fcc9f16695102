"""Where a logged episode goes: an .rrd file, a spawned native viewer, or a local web viewer.

The web viewer is Rerun's own (``rerun --serve-web``) serving a temporary .rrd, bound to
127.0.0.1 explicitly (Rerun's default is every interface).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from urllib.parse import quote

import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "uav_lerobot_viz"
BIND = "127.0.0.1"

LogFn = Callable[[rr.RecordingStream], None]


def display_available() -> bool:
    """Whether a native viewer window can open (always off Linux; on Linux, X11 or Wayland)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_executable() -> str:
    """The ``rerun`` CLI binary shipped with rerun-sdk (not its Python wrapper, so that stopping
    it stops the server)."""
    import rerun_cli

    return str(Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun"))


def _timed(rec: rr.RecordingStream, log: LogFn) -> float:
    """Run ``log`` into ``rec`` and flush; seconds taken."""
    t0 = time.perf_counter()
    log(rec)
    rec.flush()
    return time.perf_counter() - t0


def save_rrd(path: Path, log: LogFn, blueprint: rrb.Blueprint, name: str) -> float:
    """Write what ``log`` logs to ``path`` with ``blueprint`` as its default layout; seconds
    spent logging (``log`` and the flush)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(path, default_blueprint=blueprint)
    rec.send_recording_name(name)
    seconds = _timed(rec, log)
    rec.disconnect()
    return seconds


def spawn_viewer(log: LogFn, blueprint: rrb.Blueprint, name: str) -> float:
    """Start a native viewer (``rr.spawn``) and stream into it; seconds spent logging."""
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.spawn(default_blueprint=blueprint)
    rec.send_recording_name(name)
    seconds = _timed(rec, log)
    rec.disconnect()
    return seconds


def web_url(web_port: int, grpc_port: int) -> str:
    """The web viewer's address, connected to the local gRPC server."""
    proxy = quote(f"rerun+http://{BIND}:{grpc_port}/proxy", safe="")
    return f"http://{BIND}:{web_port}/?url={proxy}"


def serve_web(
    log: LogFn, blueprint: rrb.Blueprint, name: str, web_port: int, grpc_port: int
) -> None:
    """Save to a temporary .rrd, serve it with Rerun's web viewer on 127.0.0.1 and print the
    URL; blocks until the server exits or Ctrl-C."""
    with tempfile.TemporaryDirectory(prefix="uav-viz-") as tmp:
        path = Path(tmp) / "episode.rrd"
        seconds = save_rrd(path, log, blueprint, name)
        print(f"logged in {seconds:.2f} s")
        cmd = [
            rerun_executable(), "--serve-web", "--bind", BIND,
            "--port", str(grpc_port), "--web-viewer-port", str(web_port), str(path),
        ]  # fmt: skip
        with subprocess.Popen(cmd) as server:
            print(f"web viewer: {web_url(web_port, grpc_port)}  (Ctrl-C to stop)", flush=True)
            try:
                server.wait()
            except KeyboardInterrupt:
                server.terminate()
                server.wait()
