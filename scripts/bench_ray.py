"""Episodes per second of ``uav-eval`` on the local backend (``--workers`` processes) and on Ray
(``--backend=ray``, a Ray of this machine with as many CPUs), on the same short set of episodes.

Usage: ``python scripts/bench_ray.py [--policy frontier] [--scene test_A] [--starts 12]
[--time-limit-s 300] [--workers 2] [--ray-address HOST:PORT]``

Prints the machine, each backend's time to start (Ray's start or connection) and to run the
episodes, episodes/s, and whether both wrote the same ``episodes.csv``. With ``--ray-address``
the Ray side joins that cluster instead (its CPUs, not ``--workers``, then set its width). On a
shared machine both figures also depend on the other load (the load average is printed).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, RayArgs, plan_evaluation
from uav_lerobot.evaluation.pipeline import evaluate, open_executor, write_outputs
from uav_lerobot.evaluation.report import EPISODES_CSV


def machine() -> str:
    """CPU model, core count and load average of this machine."""
    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = [
            ln.split(":", 1)[1].strip()
            for ln in cpuinfo.read_text().splitlines()
            if ln.startswith("model name")
        ]
        model = names[0] if names else model
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    return f"{model}, {os.cpu_count()} CPUs, load average {load}"


def bench(cfg: EvalConfig) -> tuple[float, float, int]:
    """Seconds to open the backend, seconds to run and write the episodes, episode count."""
    plan = plan_evaluation(cfg)
    start = time.perf_counter()
    with open_executor(cfg) as executor:
        opened = time.perf_counter()
        result = evaluate(plan, executor)
        write_outputs(result)
        done = time.perf_counter()
    return opened - start, done - opened, len(result.records)


def main() -> None:
    """Run both backends on the same episodes and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="frontier")
    parser.add_argument("--scene", default="test_A")
    parser.add_argument("--starts", type=int, default=12)
    parser.add_argument("--time-limit-s", type=float, default=300.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ray-address", default=None)
    args = parser.parse_args()

    out = Path(tempfile.mkdtemp(prefix="bench_ray_"))
    print(f"machine: {machine()}")
    print(
        f"episodes: {args.policy} on {args.scene}, {args.starts} starts, "
        f"{args.time_limit_s:g} s limit"
    )
    figures = {}
    for backend in ("local", "ray"):
        cfg = EvalConfig(
            policy=PolicyArgs(name=args.policy),
            scene=args.scene,
            starts=args.starts,
            time_limit_s=args.time_limit_s,
            workers=args.workers,
            backend=backend,
            ray=RayArgs(address=args.ray_address if backend == "ray" else None),
            output_dir=str(out / backend),
            progress=False,
        )
        open_s, run_s, n = bench(cfg)
        figures[backend] = n / run_s
        where = f"{args.workers} workers" if backend == "local" else "Ray"
        if backend == "ray":
            where += f" at {args.ray_address}" if args.ray_address else f", {args.workers} CPUs"
        print(
            f"{backend:5} ({where}): start {open_s:.1f} s, {n} episodes in {run_s:.1f} s, "
            f"{n / run_s:.2f} episodes/s ({n / (open_s + run_s):.2f} with the start)"
        )
    same = (out / "local" / EPISODES_CSV).read_bytes() == (out / "ray" / EPISODES_CSV).read_bytes()
    print(f"ray / local: {figures['ray'] / figures['local']:.2f}x; same episodes.csv: {same}")
    print(f"outputs: {out}")


if __name__ == "__main__":
    main()
