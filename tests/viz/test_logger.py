"""log_episode + episode_blueprint on a synthetic episode, read back from the saved .rrd."""

from pathlib import Path

import numpy as np
import pytest
from rerun.experimental import RrdReader
from rrd_read import column, entity_rows, frames, scalars, static_value, verify_rrd

from uav_lerobot.scenes.semantics import SEMANTIC_COLORS
from uav_lerobot.viz.bench import synthetic_episode
from uav_lerobot.viz.blueprint import episode_blueprint
from uav_lerobot.viz.episode import Episode
from uav_lerobot.viz.logger import MapFrame, log_episode
from uav_lerobot.viz.viewer import save_rrd

STEPS = 38


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Episode, Path]:
    episode = synthetic_episode(STEPS, scene="tiny", grid_every=4)
    path = tmp_path_factory.mktemp("logger") / "episode.rrd"
    save_rrd(path, lambda rec: log_episode(rec, episode), episode_blueprint(), episode.title)
    return episode, path


def test_entity_tree_and_rows_per_entity(saved: tuple[Episode, Path]) -> None:
    episode, path = saved
    grid_rows = len(range(0, STEPS, 4)) + 1  # every 4th step and the last one
    assert entity_rows(path) == {
        "/map/grid": grid_rows,
        "/map/drone": STEPS,
        "/map/heading": STEPS,
        "/map/trajectory": STEPS - 1,
        "/camera/depth": STEPS,
        "/camera/semantic": STEPS,
        "/egocentric/occupancy": STEPS,
        "/plots/action/forward": STEPS,
        "/plots/action/yaw_rate": STEPS,
        "/plots/reward": STEPS,
        "/plots/coverage": STEPS,
        "/events": len(episode.events),
    }
    assert entity_rows(path, "sim_time") == entity_rows(path)
    static = {c.entity_path for c in RrdReader(path).store().stream().to_chunks() if c.is_static}
    assert {"/map/plan", "/map/grid", "/camera/semantic", "/camera/depth"} <= static


def test_values_match_the_episode(saved: tuple[Episode, Path]) -> None:
    episode, path = saved
    steps, coverage = scalars(path, "/plots/coverage")
    np.testing.assert_array_equal(steps, np.arange(STEPS))
    np.testing.assert_array_equal(coverage, episode.coverage)
    _, yaw_rate = scalars(path, "/plots/action/yaw_rate")
    np.testing.assert_allclose(yaw_rate, episode.actions[:, 1], rtol=1e-6)
    _, semantic = frames(path, "/camera/semantic", "SegmentationImage:buffer", np.uint8, (48, 64))
    np.testing.assert_array_equal(semantic, episode.semantic)
    _, depth = frames(path, "/camera/depth", "DepthImage:buffer", np.float32, (48, 64))
    np.testing.assert_array_equal(depth, episode.depth)
    assert static_value(path, "/camera/depth", "DepthImage:meter") == [1.0]
    grid_steps, grids = frames(
        path, "/map/grid", "SegmentationImage:buffer", np.uint8, episode.grid_spec.shape
    )
    np.testing.assert_array_equal(grid_steps, episode.grid_steps)
    np.testing.assert_array_equal(grids[:, ::-1], episode.grids)  # logged north-up
    _, texts = column(path, "/events", "TextLog:text")
    assert [t[0] for t in texts] == [e.text for e in episode.events]


def test_sim_time_is_step_times_dt(saved: tuple[Episode, Path]) -> None:
    episode, path = saved
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path == "/plots/coverage" and not chunk.is_static:
            batch = chunk.to_record_batch()
            ns = batch.column("sim_time").cast("int64").to_numpy()
            steps = batch.column("step").to_numpy()
            np.testing.assert_array_equal(ns, np.round(steps * episode.dt * 1e9).astype(np.int64))


def test_map_layers_share_the_plan_pixel_space(saved: tuple[Episode, Path]) -> None:
    episode, path = saved
    frame = MapFrame.for_plan(episode.plan)
    _, positions = column(path, "/map/drone", "Points2D:positions")
    np.testing.assert_allclose(
        np.array([p[0] for p in positions]), frame.pixels(episode.pose[:, :2]), atol=1e-3
    )
    # The grid's lower-left corner (world origin) lands on its plan pixel.
    translation = np.array(static_value(path, "/map/grid", "Transform3D:translation")[0])
    scale = static_value(path, "/map/grid", "Transform3D:scale")[0][0]
    spec = episode.grid_spec
    lower_left = translation[:2] + scale * np.array([0.0, spec.ny])
    np.testing.assert_allclose(lower_left, frame.pixels(np.array([spec.origin]))[0], atol=1e-3)
    assert scale == pytest.approx(spec.resolution * frame.to_px.px_per_m)
    # Trajectory segment k ends at the drone position of step k.
    steps, strips = column(path, "/map/trajectory", "LineStrips2D:strips")
    np.testing.assert_array_equal(steps, np.arange(1, STEPS))
    np.testing.assert_allclose(
        np.array([s[0][1] for s in strips]), frame.pixels(episode.pose[1:, :2]), atol=1e-3
    )


def test_annotation_contexts_name_the_classes(saved: tuple[Episode, Path]) -> None:
    _, path = saved
    (semantic,) = static_value(path, "/camera/semantic", "AnnotationContext:context")
    labels = [c["class_description"]["info"]["label"] for c in semantic]
    assert labels == ["wall", "door", "floor", "ceiling", "unlabeled", "unknown"]
    colors = [c["class_description"]["info"]["color"] for c in semantic]
    assert colors == [(r << 24) | (g << 16) | (b << 8) | 255 for r, g, b in SEMANTIC_COLORS]
    (cells,) = static_value(path, "/map/grid", "AnnotationContext:context")
    assert [c["class_description"]["info"]["label"] for c in cells] == [
        "unknown",
        "free",
        "occupied",
    ]


def test_blueprint_is_saved_with_the_recording(saved: tuple[Episode, Path]) -> None:
    _, path = saved
    reader = RrdReader(path)
    (blueprint,) = reader.blueprints()
    chunks = reader.stream(store=blueprint).to_chunks()
    origins = set()
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            origins |= {v[0] for v in batch.column("ViewBlueprint:space_origin").to_pylist()}
    assert origins == {
        "/map", "/camera/depth", "/camera/semantic", "/egocentric/occupancy",
        "/plots/action", "/plots/reward", "/plots/coverage", "/events",
    }  # fmt: skip
    assert any("overrides/map/trajectory" in c.entity_path for c in chunks)


def test_rrd_verify_accepts_the_file(saved: tuple[Episode, Path]) -> None:
    verify_rrd(saved[1])
