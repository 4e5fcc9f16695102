"""Env throughput on this machine: policy steps/s per core and for the batched vector env.

Usage: ``python scripts/bench_env.py [--scene train_1] [--steps 4000] [--num-envs 8,16,32]``.

Prints, for one core, policy steps/s with random actions (resets included) for O4 with each
controller and for O3 (full 48x64 images), the batched vector env's steps/s on 2 cores for
each of ``--num-envs`` (alternating with one-core rounds) against two lone envs stepped in two
processes at once (the most a second core can add here), and the cost of the bare primitives
of one step (64-ray ``mj_multiRay`` + 25 MuJoCo substeps + grid update) with the env's O4-ideal
rate as a fraction of the primitives' limit.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import time
import timeit

import mujoco
import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.vector import BatchedVectorEnv
from uav_lerobot.scenes.mjcf import SCENE_GROUP


def single_env_rate(steps: int, barrier=None, **kwargs) -> tuple[float, int]:
    """Steps/s of one env in this process and its reset count (random actions, resets included);
    with ``barrier``, the timing starts when every party has warmed up."""
    env = ExploreEnv(**kwargs)
    rng = np.random.default_rng(0)
    actions = rng.uniform([0, -1], [1, 1], size=(steps, 2)).astype(np.float32)
    env.reset(seed=0)
    for a in actions[:200]:  # warm-up
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    if barrier is not None:
        barrier.wait()
    resets = 0
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
            resets += 1
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed, resets


def _timed_in_parallel(barrier, results, steps: int, kwargs: dict) -> None:
    results.put(single_env_rate(steps, barrier=barrier, **kwargs)[0])


def independent_rate(steps: int, processes: int = 2, **kwargs) -> float:
    """Total steps/s of ``processes`` lone envs, one per process, timed over the same window:
    what the cores give the step with nothing shared and nothing waited for (the ceiling of any
    vector env on this machine)."""
    ctx = mp.get_context("fork")
    barrier, results = ctx.Barrier(processes), ctx.Queue()
    workers = [
        ctx.Process(target=_timed_in_parallel, args=(barrier, results, steps, kwargs))
        for _ in range(processes)
    ]
    for w in workers:
        w.start()
    total = sum(results.get() for _ in workers)
    for w in workers:
        w.join()
    return total


def vector_env_rate(steps: int, num_envs: int, num_workers: int, **kwargs) -> float:
    """Total steps/s of the batched vector env (this process plus ``num_workers`` workers)."""
    venv = BatchedVectorEnv(num_envs, kwargs, num_workers=num_workers)
    rng = np.random.default_rng(0)
    venv.reset(seed=0)
    for _ in range(20):
        venv.step(rng.uniform([0, -1], [1, 1], size=(num_envs, 2)))
    n = max(steps // num_envs, 1)
    actions = rng.uniform([0, -1], [1, 1], size=(n, num_envs, 2)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        venv.step(a)
    elapsed = time.perf_counter() - start
    venv.close()
    return n * num_envs / elapsed


def primitives_us(scene: str) -> dict[str, float]:
    """Cost (µs) of one step's bare primitives, measured on the env's own scene objects."""
    env = ExploreEnv(scene=scene, observations="O4")
    env.reset(seed=0)
    rt = env.runtime
    m, d = rt.world.model, rt.world.data
    x, y, z, yaw = rt.world.pose
    raw = mujoco.MjData(m)
    mujoco.mj_copyData(raw, m, d)
    az = rt.camera.line_azimuths + yaw
    vec = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1).ravel()
    pnt = np.array([x, y, z])
    geomid, dist = np.empty(64, np.int32), np.empty(64)
    groups = np.zeros(6, np.uint8)
    groups[SCENE_GROUP] = 1
    scan = rt.camera.cast_line(d, x, y, z, yaw)

    def ray() -> None:
        mujoco.mj_multiRay(
            m, d, pnt, vec, groups, 1, rt.world.scene.drone_body_id, geomid, dist, None, 64, 4.0
        )

    def grid() -> None:
        rt.grid.reset()
        rt.grid.integrate_rays(x, y, az, scan.ranges, scan.hit, 4.0)

    def best(fn, number: int) -> float:
        return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6

    out = {
        "mj_multiRay (64 rays)": best(ray, 2000),
        "mj_step x 25": best(lambda: mujoco.mj_step(m, raw, 25), 500),
        "grid update (64 rays)": best(grid, 2000),
    }
    out["total"] = sum(out.values())
    return out


def main() -> None:
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="train_1")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument(
        "--num-envs", default="8,16,32", help="comma-separated vector env sizes to measure"
    )
    parser.add_argument(
        "--rounds", type=int, default=5, help="alternating vector / one-core rounds"
    )
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, mujoco {mujoco.__version__}; scene {args.scene}"
    )

    rates = {}
    for label, kwargs, steps, target in (
        ("O4 ideal", {"observations": "O4", "controller": "ideal"}, args.steps, 4000),
        ("O4 quadrotor", {"observations": "O4", "controller": "quadrotor"}, args.steps // 2, 1200),
        (
            "O3 ideal (full images)",
            {"observations": "O3", "controller": "ideal"},
            args.steps // 4,
            500,
        ),
    ):
        rate, resets = single_env_rate(steps, scene=args.scene, **kwargs)
        rates[label] = rate
        print(f"{label:<26} {rate:8.0f} steps/s on 1 core  ({resets} resets; target >= {target})")

    prim = primitives_us(args.scene)
    limit = 1e6 / prim["total"]
    print("primitives per step: " + ", ".join(f"{k} {v:.1f} us" for k, v in prim.items()))
    print(
        f"primitives' limit {limit:.0f} steps/s; O4 ideal reaches "
        f"{100 * rates['O4 ideal'] / limit:.0f}% of it (target >= 70%)"
    )

    # This VM's speed drifts by +-30 % within a minute, so the vector env and one core are
    # measured in alternating rounds and each round's ratio is reported.
    # Besides one env alone (the target's baseline), the same vector env stepped on one core
    # (no worker) gives the parallel speed-up of the same workload.
    sizes = [int(n) for n in args.num_envs.split(",")]
    ratios: dict[int, list[float]] = {n: [] for n in sizes}
    same: dict[int, list[float]] = {n: [] for n in sizes}
    # Two lone envs in two processes at once, against one alone: how much a second core adds
    # to this workload on this machine, whatever the vector env does.
    ceiling: list[float] = []
    for _ in range(args.rounds):
        one, _ = single_env_rate(args.steps, scene=args.scene, observations="O4")
        pair = independent_rate(args.steps, scene=args.scene, observations="O4")
        ceiling.append(pair / one)
        print(
            f"two lone envs in 2 processes at once: {pair:8.0f} steps/s vs one alone {one:.0f} "
            f"= {pair / one:.2f}x"
        )
        for n in sizes:
            one, _ = single_env_rate(args.steps, scene=args.scene, observations="O4")
            vec = vector_env_rate(args.steps * 2, n, 1, scene=args.scene, observations="O4")
            serial = vector_env_rate(args.steps, n, 0, scene=args.scene, observations="O4")
            ratios[n].append(vec / one)
            same[n].append(vec / serial)
            print(
                f"vector env, {n} envs on 2 cores (this process + 1 worker): {vec:8.0f} "
                f"steps/s vs one env on one core {one:.0f} = {vec / one:.2f}x, vs the {n} "
                f"envs on one core {serial:.0f} = {vec / serial:.2f}x"
            )
    print(
        f"two lone envs at once: median {np.median(ceiling):.2f}x one alone over {args.rounds} "
        "rounds (the ceiling of a vector env here)"
    )
    for n in sizes:
        print(
            f"vector env, {n} envs: median {np.median(ratios[n]):.2f}x one env on one core over "
            f"{args.rounds} rounds (target >= 1.5x; {np.median(ratios[n]) / np.median(ceiling):.0%}"
            f" of the ceiling); {np.median(same[n]):.2f}x the same envs on one core"
        )


if __name__ == "__main__":
    main()
