"""Wall time of a ``uav-eval`` baseline run on this machine (target: frontier, 3 test scenes x 60
starts, in <= 10 minutes on 2 cores).

Usage: ``python scripts/bench_eval.py [--policy frontier | --policy-path CHECKPOINT]
[--starts 60] [--workers 2] [--scenes test_A,test_B,test_C] [--time-limit-s 1500]
[--output-dir DIR]``

Runs the evaluation exactly as ``uav-eval`` does (outputs into ``--output-dir``, default a
temporary folder) and prints the wall time, the throughput and, for fewer starts than the
scenes have, the wall time extrapolated to every start (episodes are assumed to last as long on
average as those measured, so treat it as an estimate). On a shared machine the wall time also
depends on the other load: the CPU time of this process and its workers, divided by the worker
count, is what the run would take on otherwise idle cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time

from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, plan_evaluation
from uav_lerobot.evaluation.pipeline import evaluate, write_outputs
from uav_lerobot.scenes.catalog import load_scene

TARGET_S = 600.0


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="frontier", help="baseline(s): frontier, random")
    parser.add_argument(
        "--policy-path", default=None, help="a checkpoint instead (pretrained_model/)"
    )
    parser.add_argument("--scenes", default="test_A,test_B,test_C")
    parser.add_argument("--starts", type=int, default=None, help="starts per scene (default all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--time-limit-s", type=float, default=1500.0)
    parser.add_argument("--output-dir", default=None)
    args = parser.parse_args()

    out = args.output_dir or tempfile.mkdtemp(prefix="bench_eval_")
    cfg = EvalConfig(
        policy=PolicyArgs(name=None if args.policy_path else args.policy, path=args.policy_path),
        scenes=args.scenes,
        starts=args.starts,
        workers=args.workers,
        time_limit_s=args.time_limit_s,
        output_dir=out,
    )
    plan = plan_evaluation(cfg)
    start = time.perf_counter()
    cpu_start = _cpu_seconds()
    result = evaluate(plan)
    run_s = time.perf_counter() - start
    write_outputs(result)
    total_s = time.perf_counter() - start
    cpu_s = _cpu_seconds() - cpu_start

    n = len(result.records)
    steps = sum(r.steps for r in result.records)
    sim_s = sum(r.time_s for r in result.records)
    every = sum(len(load_scene(s).evaluation_starts.poses()) for s in plan.scenes)
    full = every * len(plan.policies)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    policy = args.policy_path or args.policy
    print(f"policy {policy} on {args.scenes}: {n} episodes on {args.workers} worker(s)")
    print(f"wall time: {run_s:.1f} s episodes + {total_s - run_s:.1f} s outputs = {total_s:.1f} s")
    idle_s = cpu_s / min(args.workers, os.cpu_count() or 1)
    print(f"CPU time: {cpu_s:.1f} s, i.e. {idle_s:.1f} s of wall time on idle cores")
    print(
        f"throughput: {steps} env steps, {steps / run_s:.0f} steps/s, "
        f"{sim_s / run_s:.0f}x real time, {60 * n / run_s:.1f} episodes/min"
    )
    scale = full / n
    if n < full:
        print(
            f"extrapolated to all {full} episodes: {total_s * scale:.0f} s wall, "
            f"{idle_s * scale:.0f} s on idle cores"
        )
    for label, value in (("wall", total_s * scale), ("idle-core", idle_s * scale)):
        verdict = "within" if value <= TARGET_S else "over"
        print(f"target <= {TARGET_S:.0f} s for all starts ({label}): {verdict} ({value:.0f} s)")
    print(f"outputs: {out}")
    if not result.complete:
        print("interrupted: the figures cover only the finished episodes")


if __name__ == "__main__":
    main()
