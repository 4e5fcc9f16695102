"""Turn a recorded LeRobotDataset episode back into an :class:`Episode`.

Frames are decoded with the recorder's :func:`~uav_lerobot.data.features.decode_frame`; the
scene comes from the episode's provenance. The dataset stores only the egocentric map, so the
world grid is rebuilt by replaying each frame's depth line from its pose into a fresh
:class:`~uav_lerobot.mapping.grid.OccupancyGrid` of the scene (the same camera azimuths, grid
and explorable mask as the env's): z-depth below the sensor range is a hit at range
``depth / cos(azimuth)``, depth at the range is a ray without a hit. Depth noise recorded into the
dataset is replayed as it is. The stored depth is rounded to float32, so a hit on a surface lying
exactly on a cell edge (furniture at a multiple of 0.1 m) may land in the neighbouring cell: the
rebuilt grid agrees with the env's on all but a few cells (99.7 % or more in the tests).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from uav_lerobot.data.features import DEPTH_KEY, OCCUPANCY_KEY, SEMANTIC_KEY, decode_frame
from uav_lerobot.data.provenance import episode_provenance
from uav_lerobot.envs.scene_runtime import SceneRuntime, scene_runtime_factory
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_DRONE
from uav_lerobot.viz.episode import GRID_EVERY, Episode, Event, room_events, snapshot_due

#: Dataset features the view decodes besides the pose, action, reward and coverage.
VIEWED_FEATURES = (DEPTH_KEY, SEMANTIC_KEY, OCCUPANCY_KEY)


def replay_grid(
    rt: SceneRuntime, pose: np.ndarray, depth_lines: np.ndarray, every: int = GRID_EVERY
) -> tuple[np.ndarray, np.ndarray]:
    """World-grid snapshots ``(steps (M,), grids (M, ny, nx))`` of the scene of ``rt`` after
    folding in the depth lines (N, 64) seen from ``pose`` (N, 4), every ``every`` steps and at
    the last one (``rt.grid`` is reset first and holds the final grid afterwards)."""
    grid = rt.grid
    grid.reset()
    azimuths = rt.camera.line_azimuths
    cos = np.cos(azimuths)
    max_range = DEFAULT_CAMERA.max_range
    steps, grids = [], []
    last = len(pose) - 1
    for k, ((x, y, _, yaw), depth) in enumerate(zip(pose, depth_lines, strict=True)):
        depth = np.asarray(depth, dtype=np.float64)
        hit = depth < max_range
        ranges = np.where(hit, depth / cos, max_range).astype(np.float32)  # as the camera's
        grid.integrate_rays(float(x), float(y), float(yaw) + azimuths, ranges, hit, max_range)
        if snapshot_due(k, every) or k == last:
            steps.append(k)
            grids.append(grid.states.copy())
    return np.array(steps), np.stack(grids)


def _outcome(step: int, last: dict[str, np.ndarray]) -> list[Event]:
    if not last["done"][0]:
        return []
    if last["success"][0]:
        return [Event(step, "INFO", "success: coverage target reached")]
    if last["truncated"][0]:
        return [Event(step, "INFO", "episode ended without a terminal state (time limit or save)")]
    x, y = (float(v) for v in last["pose"][:2])
    return [Event(step, "ERROR", f"collision after leaving ({x:.2f}, {y:.2f})")]


def dataset_episode(
    repo_id: str, episode: int, root: str | Path | None = None, grid_every: int = GRID_EVERY
) -> Episode:
    """Episode ``episode`` of the local LeRobotDataset ``repo_id`` (at ``root``), world grid
    every ``grid_every`` steps. ``ValueError`` if there is no such local dataset (it is never
    fetched from a Hub), it lacks a feature the view needs, or the episode does not exist or
    records no scene."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.recorder import default_root

    root = Path(root) if root is not None else default_root(repo_id)
    if not (root / "meta" / "info.json").is_file():
        raise ValueError(
            f"no local dataset {repo_id!r} at {root} (meta/info.json missing): give --root, or "
            "fetch it first with uav-hub pull"
        )
    ds = LeRobotDataset(repo_id, root=root)
    missing = [k for k in VIEWED_FEATURES if k not in ds.meta.features]
    if missing:
        raise ValueError(
            f"dataset {repo_id!r} at {root} has no {', '.join(missing)}: uav-viz shows "
            "datasets with every feature uav-record writes (not a copy slimmed for training)"
        )
    if not 0 <= episode < ds.meta.total_episodes:
        raise ValueError(f"{repo_id} has episodes 0..{ds.meta.total_episodes - 1}, not {episode}")
    record = next(p for p in episode_provenance(ds.root) if p["episode_index"] == episode)
    scene = record.get("scene")
    if not scene:
        raise ValueError(f"episode {episode} of {repo_id} records no scene in its provenance")
    ep_meta = ds.meta.episodes[episode]
    rows = range(int(ep_meta["dataset_from_index"]), int(ep_meta["dataset_to_index"]))
    frames = [decode_frame(ds[i], depth_unit=ds.depth_output_unit) for i in rows]

    def stack(key: str) -> np.ndarray:
        return np.stack([f[key] for f in frames])

    pose = stack("pose").astype(np.float64)
    if "flip" in str(record.get("augmentation", "")):
        # Mirrored episodes' poses live in the mirrored floor plan (see docs/augmentation.md).
        from uav_lerobot.scenes.transforms import write_mirrored_scene

        scene_dir = Path(tempfile.gettempdir()) / "uav_lerobot_mirrored_scenes"
        scene = str(write_mirrored_scene(scene, scene_dir))
    rt = scene_runtime_factory(DEFAULT_DRONE, "ideal", DEFAULT_CAMERA)(scene)
    steps, grids = replay_grid(rt, pose, stack("depth_line"), grid_every)
    plan = rt.plan
    final = record.get("final_coverage")  # after the last action, which no frame shows
    expert = record.get("expert", "unknown pilot")
    title = f"{repo_id} episode {episode}: {expert} on {scene}"
    return Episode(
        title=title,
        plan=plan,
        grid_spec=rt.grid.spec,
        dt=1.0 / ds.fps,
        pose=pose,
        depth=stack("depth"),
        semantic=stack("semantic"),
        occupancy=stack("occupancy"),
        coverage=stack("coverage")[:, 0].astype(np.float64),
        actions=stack("action"),
        rewards=stack("reward")[:, 0].astype(np.float64),
        final_coverage=final,
        grid_steps=steps,
        grids=grids,
        events=[
            Event(0, "INFO", title),
            *room_events(plan, pose),
            *([] if final is None else [Event(len(frames), "INFO", f"end coverage {final:.1%}")]),
            *_outcome(len(frames), frames[-1]),
        ],
    )
