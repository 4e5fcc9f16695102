"""Time the columnar logging of a long synthetic episode: ``python -m uav_lerobot.viz.bench``.

The episode is shaped like a real one (48x64 depth and semantic images, 64x64 egocentric map,
the scene's world grid every ``grid_every`` steps) with random image content, the worst case
for file size. Prints the logging time (``log_episode`` plus the flush to disk) and the size.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_lerobot.cli_args import parse_config
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_CLOCK
from uav_lerobot.viz.blueprint import episode_blueprint
from uav_lerobot.viz.episode import GRID_EVERY, Episode, Event
from uav_lerobot.viz.logger import log_episode
from uav_lerobot.viz.viewer import save_rrd


def synthetic_episode(
    steps: int, scene: str = "train_1", grid_every: int = GRID_EVERY, seed: int = 0
) -> Episode:
    """A ``steps``-state episode on ``scene``: the drone circles the floor's centre, images are
    random class ids and depths, and the grid fills column by column."""
    rng = np.random.default_rng(seed)
    plan = load_scene(scene)
    spec = GridSpec.for_plan(plan)
    b = plan.bounds
    t = np.linspace(0.0, 8 * np.pi, steps)
    radius = 0.3 * min(b.width, b.height)
    cx, cy = (b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2
    pose = np.stack(
        [cx + radius * np.cos(t), cy + radius * np.sin(t), np.full(steps, 1.2), t + np.pi / 2],
        axis=1,
    )
    grid_steps = np.unique(np.append(np.arange(0, steps, grid_every), steps - 1))
    grids = np.full((len(grid_steps), *spec.shape), CellState.UNKNOWN, dtype=np.uint8)
    for i, step in enumerate(grid_steps):
        grids[i, :, : (step + 1) * spec.nx // steps] = CellState.FREE
    h, w = DEFAULT_CAMERA.height, DEFAULT_CAMERA.width
    return Episode(
        title=f"synthetic {steps}-step episode on {scene}",
        plan=plan,
        grid_spec=spec,
        dt=DEFAULT_CLOCK.policy_dt,
        pose=pose,
        depth=rng.uniform(0.0, DEFAULT_CAMERA.max_range, (steps, h, w)).astype(np.float32),
        semantic=rng.integers(0, 6, (steps, h, w), dtype=np.uint8),
        occupancy=rng.integers(0, 4, (steps, 64, 64), dtype=np.uint8),
        coverage=np.linspace(0.0, 0.8, steps),
        actions=rng.uniform((0.0, -1.0), (1.0, 1.0), (steps, 2)).astype(np.float32),
        rewards=rng.normal(size=steps),
        grid_steps=grid_steps,
        grids=grids,
        events=[Event(0, "INFO", "start"), Event(steps - 1, "INFO", "end")],
    )


@dataclass
class BenchConfig:
    """Options of the logging benchmark."""

    steps: int = 6000  # episode length (policy steps)
    scene: str = "train_1"  # scene whose plan and grid size are used
    grid_every: int = GRID_EVERY  # world-grid stride
    repeats: int = 3  # runs; the best is reported


def main() -> None:
    """Log the synthetic episode ``repeats`` times to a temporary .rrd and print timings."""
    cfg = parse_config(BenchConfig, sys.argv[1:], prog="python -m uav_lerobot.viz.bench")
    episode = synthetic_episode(cfg.steps, cfg.scene, cfg.grid_every)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        for _ in range(cfg.repeats):
            times.append(
                save_rrd(path, lambda rec: log_episode(rec, episode), episode_blueprint(), "bench")
            )
        size = path.stat().st_size
    print(
        f"{cfg.steps} steps on {cfg.scene} (grid every {cfg.grid_every}): logged in "
        f"{min(times):.2f} s (best of {cfg.repeats}; all {', '.join(f'{t:.2f}' for t in times)}), "
        f"{size / 2**20:.0f} MiB"
    )


if __name__ == "__main__":
    main()
