"""Benchmark recording to a LeRobot dataset, and project the thesis recipe's recording time.

    .venv/bin/python scripts/bench_record.py                      # 1 episode per training scene
    .venv/bin/python scripts/bench_record.py --time-limit-s=300   # shorter episodes, quicker
    .venv/bin/python scripts/bench_record.py --recipe=datasets/thesis_expert.yaml   # the real one

Default mode records one frontier episode per training scene (``reactive`` when
``uav_lerobot.experts.frontier`` is missing, which it says) into a temporary dataset and reports:
rollout cost without recording, recording frames/s, the per-episode commit and reopen costs of
the crash-safe design, and the projected time of the recipe (target: under 15 min). With
``--recipe`` it records that recipe for real and reports the actual time.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

TARGET_MIN = 15.0
REPO_ROOT = Path(__file__).resolve().parents[1]


def _isolate(tmp: Path) -> None:
    """Keep LeRobot's and datasets' caches in ``tmp`` (before they are imported)."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ["HF_HOME"] = str(tmp / "hf_home")
    os.environ["HF_LEROBOT_HOME"] = str(tmp / "lerobot_home")


class Timer:
    """Accumulates the wall time of wrapped calls."""

    def __init__(self) -> None:
        self.total = 0.0
        self.calls = 0

    def wrap(self, fn):
        """``fn`` timed into this timer."""

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - start
                self.calls += 1

        return timed


def rollout_ms_per_step(expert: str, scene: str, steps: int, seed: int) -> float:
    """Env + expert CPU cost without recording (ms per step)."""
    from uav_lerobot.data.record_cli import make_pilot
    from uav_lerobot.envs.explore_env import ExploreEnv

    env = ExploreEnv(scene=scene, observations="all")
    obs, _ = env.reset(seed=seed)
    pilot = make_pilot(expert, seed=seed)
    pilot.reset(env)
    start, n = time.process_time(), 0
    for n in range(1, steps + 1):  # noqa: B007 - n is the step count after the loop
        obs, _, terminated, truncated, _ = env.step(pilot.act(env, obs))
        if terminated or truncated:
            break
    return (time.process_time() - start) / n * 1000


def record(entries, root: Path) -> dict:
    """Record ``entries`` into ``root``; wall times of the whole run, commits and reopens."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.record_cli import record_entries
    from uav_lerobot.data.recorder import DatasetRecorder

    commit, save, reopen = Timer(), Timer(), Timer()
    real_resume, real_save = LeRobotDataset.resume, LeRobotDataset.save_episode
    LeRobotDataset.resume = classmethod(reopen.wrap(real_resume.__func__))
    LeRobotDataset.save_episode = save.wrap(real_save)
    try:
        start, cpu = time.perf_counter(), time.process_time()
        with DatasetRecorder("local/bench", root) as rec:
            rec.save_episode = commit.wrap(rec.save_episode)
            outcomes = record_entries(entries, rec, progress=sys.stderr.isatty())
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    finally:
        LeRobotDataset.resume, LeRobotDataset.save_episode = real_resume, real_save
    frames = sum(o.steps for o in outcomes)
    episodes = max(commit.calls, 1)
    return {
        "outcomes": outcomes,
        "wall": wall,
        "cpu": cpu,
        "frames": frames,
        "commit": commit.total / episodes,
        "reopen": reopen.total / max(reopen.calls, 1),
        # what the commit adds to LeRobot's own save_episode (finalize, journal, sidecar)
        "commit_extra": (commit.total - save.total) / episodes,
        "per_frame": (wall - reopen.total) / max(frames, 1),
        "size_mb": sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) / 2**20,
    }


def main() -> int:
    """Run the benchmark (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--recipe", help="record this recipe for real and time it")
    parser.add_argument("--time-limit-s", type=float, default=1500.0, help="bench episode limit")
    parser.add_argument("--root", help="dataset directory (default: a temporary one)")
    args = parser.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="bench-record-"))
    _isolate(tmp)
    try:
        return bench(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def bench(args: argparse.Namespace, tmp: Path) -> int:
    """The benchmark proper; scratch files (and the dataset, without ``--root``) go to ``tmp``."""
    import logging

    logging.basicConfig(level=logging.WARNING)
    from uav_lerobot.data.record_cli import RecipeEntry, load_recipe

    recipe_path = Path(args.recipe or REPO_ROOT / "datasets/thesis_expert.yaml")
    recipe = load_recipe(recipe_path)
    root = Path(args.root) if args.root else tmp / "dataset"
    cpus = os.cpu_count()
    print(f"machine: {cpus} CPUs, load average {os.getloadavg()[0]:.1f}")

    if args.recipe:
        r = record(recipe.entries, root)
        print(f"recipe {recipe_path}: {len(r['outcomes'])} episodes, {r['frames']} frames")
        print(
            f"actual time: {r['wall']:.0f} s = {r['wall'] / 60:.1f} min "
            f"({r['frames'] / r['wall']:.0f} frames/s; CPU {r['cpu']:.0f} s), "
            f"{r['size_mb']:.1f} MiB; target < {TARGET_MIN:.0f} min: "
            f"{'met' if r['wall'] / 60 < TARGET_MIN else 'NOT met'}"
        )
        return 0

    have_frontier = importlib.util.find_spec("uav_lerobot.experts.frontier") is not None
    expert = "frontier" if have_frontier else "reactive"
    if not have_frontier:
        print("NOTE: uav_lerobot.experts.frontier is missing: benchmarking the reactive pilot")
    scenes = sorted({e.scene for e in recipe.entries})
    entries = [
        RecipeEntry(
            scene=s, expert=expert, episodes=1, seed=1000 + i, time_limit_s=args.time_limit_s
        )
        for i, s in enumerate(scenes)
    ]
    rollout = rollout_ms_per_step(expert, scenes[0], 1000, 1000)
    r = record(entries, root)
    steps = {o.seed: o.steps for o in r["outcomes"]}
    per_scene = {e.scene: steps[e.seed] for e in entries}
    print(
        f"expert: {expert}; bench episodes: "
        + ", ".join(
            f"{s} {n} steps ({o.end}, coverage {o.coverage:.0%})"
            for (s, n), o in zip(per_scene.items(), r["outcomes"], strict=True)
        )
    )
    print(f"rollout without recording: {rollout:.2f} ms CPU/step")
    kib = r["size_mb"] / max(r["frames"], 1) * 1024
    print(
        f"recording: {r['frames'] / r['wall']:.0f} frames/s overall, {r['per_frame'] * 1000:.2f} "
        f"ms/frame (rollout + add_frame + save_episode), "
        f"{r['cpu'] / max(r['frames'], 1) * 1000:.2f} ms CPU/frame (the process got "
        f"{r['cpu'] / r['wall']:.0%} of a CPU), {kib:.1f} KiB/frame on disk"
    )
    print(
        f"per episode: commit {r['commit']:.2f} s (save_episode + finalize + journal), reopen "
        f"(LeRobotDataset.resume) {r['reopen']:.2f} s; the commit adds "
        f"{r['commit_extra'] * 1000:.0f} ms to LeRobot's save_episode"
    )
    frames = sum(
        e.episodes * per_scene.get(e.scene, max(per_scene.values())) for e in recipe.entries
    )
    projected = (frames * r["per_frame"] + recipe.total_episodes * r["reopen"]) / 60
    projected_cpu = frames * r["cpu"] / max(r["frames"], 1) / 60  # wall time on an idle machine
    print(
        f"projected {recipe_path.name} ({recipe.total_episodes} episodes, ~{frames} frames at the "
        f"bench episode lengths): {projected:.1f} min at this load, {projected_cpu:.1f} min of "
        f"CPU; target < {TARGET_MIN:.0f} min: {'met' if projected < TARGET_MIN else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
