"""Benchmark of the frontier expert: success, collisions, coverage, time and speed per scene.

Usage::

    python scripts/bench_frontier.py [--scenes train_1,...,test_C] [--episodes 10]
        [--mode standard|challenging] [--seed 0] [--observations O4] [--workers 1]

Test scenes (``split: test``, with fixed evaluation starts) fly from evenly spread evaluation
starts (``ExploreEnv(spawn=k)``); the other scenes from random training spawns. Episode ``i``
uses env seed and expert seed ``seed + i``. Success is coverage >= 80 % without a collision,
within the env's 1500 s limit. Closeness to walls (from the floor plan, for evaluation only):
the share of steps with the drone's centre within 0.5 m of a wall or tall furniture, and the
least such distance (the body's half-width is 0.275 m). Speed is policy steps of expert + env
per CPU second of the process running them (the meaningful figure on a shared machine) and per
wall-clock second.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.frontier import FrontierExpert
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.scenes.spawns import evaluation_start_indices

ALL_SCENES = "train_1,train_2,train_3,test_A,test_B,test_C"


@dataclass(frozen=True)
class Episode:
    """One rollout's outcome."""

    scene: str
    spawn: str
    seed: int
    coverage: float
    collided: bool
    time_s: float
    steps: int
    wall_s: float
    cpu_s: float
    wall_distance: np.ndarray  # per position: drone centre to the nearest obstacle (m)

    @property
    def success(self) -> bool:
        """Coverage >= 80 % without a collision."""
        return self.coverage >= 0.8 and not self.collided


def wall_distances(plan: FloorPlan, xy: np.ndarray, height: float = 1.2) -> np.ndarray:
    """Distance (m) from each point of ``xy`` (n, 2) to the nearest box of ``plan`` reaching
    the flight slab (``height`` +- 5 cm): evaluation only, the expert never sees the plan."""
    boxes = [b for b in scene_boxes(plan) if b.spans_height(height - 0.05, height + 0.05)]
    centre = np.array([b.center[:2] for b in boxes])
    half = np.array([b.half[:2] for b in boxes])
    cos = np.cos([b.yaw for b in boxes])
    sin = np.sin([b.yaw for b in boxes])
    d = xy[:, None, :] - centre[None]
    ex = np.abs(d[..., 0] * cos + d[..., 1] * sin) - half[:, 0]
    ey = np.abs(d[..., 1] * cos - d[..., 0] * sin) - half[:, 1]
    outside = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
    return (outside + np.minimum(np.maximum(ex, ey), 0.0)).min(axis=1)


def episode_spawns(scene: str, episodes: int, seed: int) -> list[tuple[int | str, int]]:
    """``(spawn, seed)`` per episode: evaluation starts on test scenes, training spawns
    elsewhere."""
    plan = load_scene(scene)
    if plan.split == "test" and plan.evaluation_starts is not None:
        n_total = len(plan.evaluation_starts.poses())
        picks = evaluation_start_indices(n_total, min(episodes, n_total))
        return [(k, seed + i) for i, k in enumerate(picks)]
    return [("train", seed + i) for i in range(episodes)]


def run_episode(scene: str, spawn: int | str, seed: int, mode: str, observations: str) -> Episode:
    """Fly one episode with a fresh env and expert, both seeded with ``seed``."""
    env = ExploreEnv(scene=scene, observations=observations, spawn=spawn)
    expert = FrontierExpert(mode=mode, seed=seed)
    start, start_cpu = time.perf_counter(), time.process_time()
    obs, info = env.reset(seed=seed)
    expert.reset(env)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(expert.act(env, obs))
        steps += 1
        if terminated or truncated:
            break
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    distances = wall_distances(env.runtime.plan, np.array(env.trajectory))
    env.close()
    return Episode(
        scene=scene,
        spawn=str(spawn),
        seed=seed,
        coverage=info["coverage"],
        collided=info["collided"],
        time_s=info["time_s"],
        steps=steps,
        wall_s=wall,
        cpu_s=cpu,
        wall_distance=distances,
    )


def _run(args: tuple[str, int | str, int, str, str]) -> Episode:
    return run_episode(*args)


HEADER = (
    "| scene | episodes | success % | collision % | coverage % | sim time s "
    "| steps < 0.5 m from walls % | min wall distance m | steps/CPU-s | steps/wall-s |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def summarise(scene: str, episodes: list[Episode]) -> str:
    """One markdown table row for ``scene`` (columns of :data:`HEADER`)."""
    n = len(episodes)
    success = 100.0 * sum(e.success for e in episodes) / n
    collisions = 100.0 * sum(e.collided for e in episodes) / n
    coverage = 100.0 * float(np.mean([e.coverage for e in episodes]))
    sim_time = float(np.mean([e.time_s for e in episodes]))
    steps = sum(e.steps for e in episodes)
    wall = sum(e.wall_s for e in episodes)
    cpu = sum(e.cpu_s for e in episodes)
    distances = np.concatenate([e.wall_distance for e in episodes])
    near = 100.0 * float(np.mean(distances < 0.5))
    return (
        f"| {scene} | {n} | {success:.0f} | {collisions:.0f} | {coverage:.1f} | {sim_time:.0f} "
        f"| {near:.0f} | {distances.min():.2f} | {steps / cpu:.0f} | {steps / wall:.0f} |"
    )


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print one table row per scene (and each failure)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=ALL_SCENES)
    parser.add_argument("--episodes", type=int, default=10, help="episodes per scene")
    parser.add_argument("--mode", default="standard", choices=("standard", "challenging"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--observations", default="O4")
    parser.add_argument("--workers", type=int, default=1, help="parallel processes")
    args = parser.parse_args(argv)

    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()]
    jobs = [
        (scene, spawn, seed, args.mode, args.observations)
        for scene in scenes
        for spawn, seed in episode_spawns(scene, args.episodes, args.seed)
    ]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(_run, jobs))
    else:
        results = [_run(job) for job in jobs]

    print(f"frontier expert, mode={args.mode}, observations={args.observations}")
    print(HEADER)
    for scene in scenes:
        print(summarise(scene, [e for e in results if e.scene == scene]), flush=True)
    steps = sum(e.steps for e in results)
    cpu = sum(e.cpu_s for e in results)
    wall = sum(e.wall_s for e in results)
    print(
        f"overall: {steps} steps, {cpu:.0f} CPU-s ({steps / cpu:.0f} steps/CPU-s), "
        f"{wall:.0f} wall-s in the workers ({steps / wall:.0f} steps/s)"
    )
    for e in results:
        if not e.success:
            print(
                f"  failed: {e.scene} spawn={e.spawn} seed={e.seed} "
                f"coverage={100 * e.coverage:.1f}% collided={e.collided} time={e.time_s:.0f}s"
            )


if __name__ == "__main__":
    main()
