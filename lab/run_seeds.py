"""Run one training command once per seed, one after another or as one Ray task each.

Usage::

    python lab/run_seeds.py --seeds=0,1,2 --output_dir=outputs/bc_seeds -- \
        lerobot-train --policy.type=uav_bc --dataset.repo_id=local/expert_aug ...
    python lab/run_seeds.py --seeds=0,1 --cpus=2 --backend=ray --ray.address=auto \
        --output_dir=/shared/sac_seeds -- uav-finetune --policy.path=... --steps=100000

Everything after ``--`` is the command; each seed's run gets ``--seed=N`` and
``--output_dir=OUTPUT/seed<N>`` appended, its output goes to ``OUTPUT/seed<N>.log`` and a marker
``OUTPUT/.seed<N>.done`` is written when it succeeds, so a second invocation runs only the seeds
that did not finish. A seed cut off goes on from its last checkpoint for ``uav-finetune``
(``--resume=true``); any other command starts that seed again (its folder removed). With
``--backend=ray`` each seed is one Ray task asking for ``--cpus`` CPUs, and the output folder
must be on a filesystem every node shares (docs/scale_out.md). See ``lab/jobs.py``.
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lab.jobs import Job, JobError, on_backend, run_jobs
from uav_lerobot.cli_args import comma_list
from uav_lerobot.ray_cluster import RayArgs, RayBackendError, check_backend

BIN = Path(sys.executable).parent
#: The flags this script sets per seed, refused in the command.
PER_SEED_FLAGS = ("--seed", "--output_dir", "--output-dir")


@dataclass
class SeedsConfig:
    """lab/run_seeds.py: the command after -- once per seed (--seed=N, --output_dir=OUTPUT/seedN
    appended), as local jobs one after another or one Ray task each."""

    # Comma-separated seeds.
    seeds: str = "0,1,2"
    # Each seed's run goes to OUTPUT/seed<N>/, its log to OUTPUT/seed<N>.log.
    output_dir: str = "outputs/seeds"
    # CPUs each seed's Ray task asks for (1 for lerobot-train, uav-finetune's --threads).
    cpus: int = 1
    # CPUs of a Ray started on this machine (--backend=ray without --ray.address).
    workers: int = 2
    # Where the seeds run: local (one after another) or ray (one Ray task each, all at once,
    # on the cluster of --ray.address; the output dir must be on a filesystem every node shares).
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)


def seed_jobs(command: Sequence[str], seeds: Sequence[int], out: Path, cpus: int) -> list[Job]:
    """One job per seed of ``command`` into ``out/seed<N>``; a seed folder left without its
    marker is resumed (``uav-finetune``) or removed to start again."""
    tool = command[0]
    if "/" not in tool and (BIN / tool).exists():  # the same path on every node
        tool = str(BIN / tool)
    jobs = []
    for seed in seeds:
        run = out / f"seed{seed}"
        marker = out / f".seed{seed}.done"
        resume = []
        if not marker.exists() and run.exists():
            if Path(tool).name == "uav-finetune" and (run / "checkpoints/last").exists():
                resume = ["--resume=true"]
            else:
                shutil.rmtree(run)
        cmd = [tool, *command[1:], f"--seed={seed}", f"--output_dir={run}", *resume]
        jobs.append(Job.of(cmd, out / f"seed{seed}.log", marker, cpus))
    return jobs


def _seeds(text: str) -> list[int]:
    items = comma_list(text)
    if not items or not all(i.lstrip("-").isdigit() for i in items):
        raise ValueError(f"--seeds must be comma-separated integers, got {text!r}")
    return list(dict.fromkeys(int(i) for i in items))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the seeds; exit 2 on bad flags or an unreachable cluster, 1 if a seed fails, 130
    on Ctrl-C (the running seeds stopped, the queued ones cancelled)."""
    from uav_lerobot.cli_args import parse_config

    args = list(sys.argv[1:] if argv is None else argv)
    split = args.index("--") if "--" in args else len(args)
    own, command = args[:split], args[split + 1 :]
    cfg = parse_config(SeedsConfig, own, prog="run_seeds.py")
    try:
        if not command:
            raise ValueError("give the training command after --")
        if any(a.split("=", 1)[0] in PER_SEED_FLAGS for a in command):
            raise ValueError("the command must not set --seed or --output_dir: set per seed")
        if cfg.cpus < 1 or cfg.workers < 1:
            raise ValueError("--cpus and --workers must be >= 1")
        check_backend(cfg.backend, cfg.ray)
        seeds = _seeds(cfg.seeds)
    except ValueError as e:
        print(f"run_seeds: error: {e}", file=sys.stderr)
        return 2
    out = Path(cfg.output_dir).absolute()
    try:
        with on_backend(cfg.backend, cfg.ray, cfg.workers):
            ran = run_jobs(seed_jobs(command, seeds, out, cfg.cpus), cfg.backend)
    except JobError as e:
        print(f"run_seeds: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            "run_seeds: interrupted; the same command goes on with the seeds left", file=sys.stderr
        )
        return 130
    except RayBackendError as e:  # the cluster cannot be reached
        print(f"run_seeds: error: {e}", file=sys.stderr)
        return 2
    print(f"run_seeds: {len(seeds)} seeds ({ran} run now) in {out}/seed<N>")
    return 0


if __name__ == "__main__":
    sys.exit(main())
