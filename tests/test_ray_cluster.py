"""Helpers for the Ray backends, on a loopback Ray of this machine."""

from __future__ import annotations

import json
import time

import pytest

from uav_lerobot.ray_cluster import cancel_unfinished


def test_only_unfinished_tasks_are_cancelled(ray_here: None) -> None:
    import ray

    done = ray.remote(lambda: 1).remote()
    failed = ray.remote(max_retries=0)(json.loads).remote("not json")
    ray.wait([done, failed], num_returns=2)
    running = ray.remote(lambda: time.sleep(60)).remote()
    assert cancel_unfinished([done, failed, running], force=True) == [running]
    assert ray.get(done) == 1
    with pytest.raises(ray.exceptions.RayTaskError, match="Expecting value"):
        ray.get(failed)
    with pytest.raises(ray.exceptions.TaskCancelledError):
        ray.get(running, timeout=60)
    assert cancel_unfinished([]) == []
