"""Helpers for the Ray backends, on a loopback Ray of this machine."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from uav_lerobot.ray_cluster import cancel_unfinished


def test_only_unfinished_tasks_are_cancelled(ray_here: None, tmp_path: Path) -> None:
    import ray

    done = ray.remote(lambda: 1).remote()
    failed = ray.remote(max_retries=0)(json.loads).remote("not json")
    ray.wait([done, failed], num_returns=2)
    marker = tmp_path / "started"

    def sleep_after_marking() -> None:  # local, so Ray ships it by value to its worker
        marker.touch()
        time.sleep(60)

    running = ray.remote(max_retries=0)(sleep_after_marking).remote()
    # Ray's cancel is best effort: one sent while the task is still being handed to a worker
    # can be lost, and the task then sleeps its full minute. Cancel it once it runs.
    deadline = time.monotonic() + 60.0
    while not marker.exists():
        assert time.monotonic() < deadline, "the sleeping task never started"
        assert not ray.wait([running], timeout=0.05)[0], ray.get(running)
    assert cancel_unfinished([done, failed, running], force=True) == [running]
    assert ray.get(done) == 1
    with pytest.raises(ray.exceptions.RayTaskError, match="Expecting value"):
        ray.get(failed)
    with pytest.raises(ray.exceptions.TaskCancelledError):
        ray.get(running, timeout=60)
    assert cancel_unfinished([]) == []
