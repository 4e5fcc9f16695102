"""Dataset playback: record a tiny dataset with the recorder, play its episodes with uav-viz."""

from pathlib import Path

import numpy as np
import pytest
from reference import fly
from rrd_read import column, entity_rows, frames, scalars

from uav_lerobot.data.features import decode_frame
from uav_lerobot.data.provenance import episode_provenance
from uav_lerobot.data.recorder import DatasetRecorder, record_episode
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.viz.cli import main
from uav_lerobot.viz.playback import dataset_episode
from uav_lerobot.viz.rollout import make_pilot

REPO = "local/viz_playback"
SECONDS = {"reactive": 10.0, "random": 60.0}  # episode 0 times out, episode 1 crashes

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("datasets") / "viz_playback"
    with DatasetRecorder(REPO, root=root) as recorder:
        for pilot, seconds in SECONDS.items():
            env = ExploreEnv(scene="tiny", observations="all", time_limit_s=seconds)
            provenance = {"expert": pilot, "mode": "standard", "controller": "ideal"}
            record_episode(env, make_pilot(pilot, seed=0), recorder, 0, provenance, progress=False)
    return root


def play(dataset: Path, episode: int, out: Path) -> Path:
    main([f"--repo-id={REPO}", f"--root={dataset}", f"--episode={episode}", f"--save={out}"])
    return out


@pytest.fixture(scope="module")
def episode0(dataset: Path) -> Path:
    return play(dataset, 0, dataset.parent / "episode0.rrd")


def recorded_frames(root: Path, episode: int) -> list[dict[str, np.ndarray]]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(REPO, root=root, episodes=[episode])
    return [decode_frame(ds[i], depth_unit=ds.depth_output_unit) for i in range(len(ds))]


def test_playback_matches_the_recorded_episode(dataset: Path, episode0: Path) -> None:
    recorded = recorded_frames(dataset, 0)
    n = len(recorded)
    rows = entity_rows(episode0)
    for entity in ("/camera/semantic", "/camera/depth", "/plots/coverage", "/plots/action/forward"):
        assert rows[entity] == n, entity
    assert rows["/map/trajectory"] == n - 1
    _, coverage = scalars(episode0, "/plots/coverage")
    np.testing.assert_array_equal(coverage, [f["coverage"][0] for f in recorded])
    _, reward = scalars(episode0, "/plots/reward")
    np.testing.assert_array_equal(reward, [f["reward"][0] for f in recorded])
    _, semantic = frames(
        episode0, "/camera/semantic", "SegmentationImage:buffer", np.uint8, (48, 64)
    )
    np.testing.assert_array_equal(semantic, np.stack([f["semantic"] for f in recorded]))
    _, depth = frames(episode0, "/camera/depth", "DepthImage:buffer", np.float32, (48, 64))
    np.testing.assert_allclose(depth, np.stack([f["depth"] for f in recorded]), atol=1e-6)
    _, texts = column(episode0, "/events", "TextLog:text")
    assert texts[0][0] == f"{REPO} episode 0: reactive on tiny"
    assert texts[-1][0].startswith("episode ended without a terminal state")
    # The coverage after the last action, which no frame holds, is the recorded final one.
    (prov,) = [p for p in episode_provenance(dataset) if p["episode_index"] == 0]
    shown = dataset_episode(REPO, 0, dataset)
    assert shown.end_coverage == prov["final_coverage"] >= round(shown.coverage[-1], 6)
    assert texts[-2][0] == f"end coverage {prov['final_coverage']:.1%}"


def test_replayed_world_grid_equals_the_envs(episode0: Path) -> None:
    """The grid rebuilt from depth lines and poses is the grid the env built in flight."""
    ref = fly("reactive", SECONDS["reactive"])
    last = len(ref["obs"]) - 2  # the dataset keeps no final observation
    shape = GridSpec.for_plan(load_scene("tiny")).shape
    steps, grids = frames(episode0, "/map/grid", "SegmentationImage:buffer", np.uint8, shape)
    np.testing.assert_array_equal(steps, sorted({*range(0, last + 1, 4), last}))
    for step, grid in zip(steps, grids, strict=True):
        # Hits on surfaces exactly on a cell edge may land one cell over (see playback.py).
        agreement = np.mean(grid[::-1] == ref["grid"][step])
        assert agreement > 0.995, (step, agreement)


def test_playback_of_a_crash_logs_the_collision(dataset: Path, tmp_path: Path) -> None:
    out = play(dataset, 1, tmp_path / "episode1.rrd")
    n = entity_rows(out)["/camera/semantic"]
    steps, texts = column(out, "/events", "TextLog:text")
    _, levels = column(out, "/events", "TextLog:level")
    assert texts[-1][0].startswith("collision") and levels[-1][0] == "ERROR"
    assert steps[-1] == n  # shown at the state after the last recorded action
    assert texts[0][0] == f"{REPO} episode 1: random on tiny"


def test_missing_episode_is_a_clear_error(dataset: Path, tmp_path: Path) -> None:
    args = [f"--repo-id={REPO}", f"--root={dataset}", "--episode=5", f"--save={tmp_path}/x.rrd"]
    with pytest.raises(SystemExit, match="has episodes 0..1, not 5"):
        main(args)
