"""Live rollouts: ``uav-viz --policy=...`` in a subprocess and rollout_episode, checked against
an independent loop over the env."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from reference import fly
from rrd_read import column, entity_rows, frames, scalars, verify_rrd

from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.viz.rollout import make_pilot, rollout_episode

SECONDS = 20.0


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["reactive", "frontier", "window_frontier"])
def test_cli_live_rollout_saves_the_episode(policy: str, tmp_path: Path) -> None:
    out = tmp_path / "rollout.rrd"
    cmd = [
        sys.executable, "-m", "uav_lerobot.viz.cli", f"--policy={policy}", "--scene=tiny",
        f"--seconds={SECONDS}", "--seed=0", f"--save={out}",
    ]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "logged in" in result.stdout
    verify_rrd(out)

    ref = fly(policy, SECONDS)
    n = len(ref["obs"])
    rows = entity_rows(out)
    for entity in ("/map/drone", "/camera/depth", "/camera/semantic", "/plots/coverage"):
        assert rows[entity] == n, entity
    for entity in ("/plots/action/forward", "/plots/action/yaw_rate", "/plots/reward"):
        assert rows[entity] == n - 1, entity
    assert rows["/map/grid"] == len(range(0, n - 1, 4)) + 1

    _, coverage = scalars(out, "/plots/coverage")
    np.testing.assert_array_equal(coverage, [i["coverage"] for i in ref["info"]])
    _, semantic = frames(out, "/camera/semantic", "SegmentationImage:buffer", np.uint8, (48, 64))
    np.testing.assert_array_equal(semantic, np.stack([o["semantic"] for o in ref["obs"]]))
    _, forward = scalars(out, "/plots/action/forward")
    np.testing.assert_allclose(forward, [a[0] for a in ref["action"]], rtol=1e-6)
    shape = GridSpec.for_plan(load_scene("tiny")).shape
    grid_steps, grids = frames(out, "/map/grid", "SegmentationImage:buffer", np.uint8, shape)
    assert grid_steps[-1] == n - 1
    np.testing.assert_array_equal(grids[:, ::-1], np.stack([ref["grid"][k] for k in grid_steps]))
    _, texts = column(out, "/events", "TextLog:text")
    assert any(t[0].startswith("started in room") for t in texts)


def test_collision_and_room_events_follow_the_env() -> None:
    ref = fly("random", 60.0)
    episode = rollout_episode(make_pilot("random", seed=0), "tiny", seconds=60.0, seed=0)
    collided = [i["collided"] for i in ref["info"]]
    assert any(collided), "the seeded random flight is expected to crash"
    (event,) = [e for e in episode.events if e.level == "ERROR"]
    assert event.step == collided.index(True) == episode.num_states - 1
    assert event.text.startswith("collision")
    rooms = [e for e in episode.events if "room" in e.text]
    assert len(rooms) == ref["info"][-1]["rooms_entered"]
    assert len(episode.actions) == episode.num_states - 1


def test_make_pilot_rejects_unknown_names_and_ambiguity(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown pilot"):
        make_pilot("teleport")
    with pytest.raises(ValueError, match="not both"):
        make_pilot("random", tmp_path)
    assert make_pilot("random", seed=1).kind == "random"
