"""Choose the footprint shield's thresholds for a policy on validation floors.

Usage::

    python lab/sweep_shield.py --policy_path=<checkpoint>/pretrained_model \
        --held_turns=0,0.15,0.3 --turn_rooms=off,0,0.05 --output_dir=outputs/shield_sweep
    python lab/sweep_shield.py --policy=random --scenes=tiny --starts=1 --time_limit_s=30

Runs ``uav-eval`` once per combination of ``--margins`` x ``--turn_steps`` x ``--held_turns`` x
``--turn_rooms`` (``off``: no room rule) on ``--scenes`` (default ``gen:301``..``gen:324``, floors
no training run or other choice has used) into ``OUTPUT/<setting>/``, reusing finished runs;
then writes ``sweep.md`` / ``sweep.csv`` (best first, each setting compared start for start with
the best) and ``best.json`` (the chosen setting's ``uav-eval`` flags). The rule: highest success,
then lowest collision rate, then highest AUC. Test floors are refused unless
``--allow_test_scenes=true``. With ``--backend=ray`` each setting's ``uav-eval`` is one Ray task
(``--workers`` CPUs) and the settings run at once; the outputs are the local backend's
(docs/scale_out.md). See ``lab/shield_sweep.py``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lab.jobs import JobError, on_backend, run_jobs
from lab.shield_sweep import (
    BEST_JSON,
    SWEEP_MD,
    VALIDATION_SCENES,
    SweepRun,
    check_scenes,
    collect,
    setting_job,
    shield_grid,
    write_outputs,
)
from uav_lerobot.cli_args import comma_list
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.ray_cluster import RayArgs, RayBackendError, check_backend


@dataclass
class SweepConfig:
    """lab/sweep_shield.py: a grid of shield thresholds, each evaluated with uav-eval;
    the best has the highest success, then the lowest collision rate, then the highest AUC."""

    # LeRobot checkpoint folder (`pretrained_model/` of type uav_bc or uav_sac).
    policy_path: str | None = None
    # Or a built-in baseline (frontier, window_frontier, random).
    policy: str | None = None
    # Comma-separated validation floors.
    scenes: str = ",".join(VALIDATION_SCENES)
    # Starts per floor (evenly spread, as uav-eval --starts).
    starts: int = 5
    # The grid is the product of the next four comma-separated lists (uav-eval's --shield-*).
    # Closest gap between the body and the mapped walls (m).
    margins: str = "0.1"
    # Steps an escape turn may go on until a straight move is accepted (0: one step).
    turn_steps: str = "12"
    # Yaw-rate fraction below which a vetoed, nearly still action counts as held.
    held_turns: str = "0,0.15,0.3"
    # Room to turn in place (m); "off" leaves the rule off.
    turn_rooms: str = "off,0,0.05"
    # Episode time limit (s of sim time).
    time_limit_s: float = TIME_LIMIT_S
    # uav-eval's base seed (the same in every setting, so the runs pair start for start).
    seed: int = 0
    # uav-eval worker processes (with --backend=ray: the CPUs each setting's task asks for, and
    # of a Ray started on this machine).
    workers: int = 2
    # Where the settings' uav-eval runs go: local (one after another) or ray (one Ray task each,
    # all at once, on the cluster of --ray.address; the output folder must be on a filesystem
    # every node shares). The outputs are the same either way.
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)
    # Where each setting's run (OUTPUT/<setting>/) and sweep.md/.csv, best.json go.
    output_dir: str = "outputs/shield_sweep"
    # Allow test floors among --scenes (their results would then be optimistic).
    allow_test_scenes: bool = False


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep and write its tables; exit 2 on bad flags or an unreachable cluster, 1 if
    a run fails, 130 on Ctrl-C."""
    from uav_lerobot.cli_args import parse_config

    # The grid's lists reach their str fields as written ("off" stays "off", not YAML's False).
    cfg = parse_config(SweepConfig, sys.argv[1:] if argv is None else argv, prog="sweep_shield.py")
    try:
        if (cfg.policy_path is None) == (cfg.policy is None):
            raise ValueError("give one of --policy_path or --policy")
        if cfg.starts < 1 or cfg.workers < 1 or not cfg.time_limit_s > 0:
            raise ValueError("--starts and --workers must be >= 1, --time_limit_s > 0")
        check_backend(cfg.backend, cfg.ray)
        scenes = tuple(comma_list(cfg.scenes))
        check_scenes(scenes, cfg.allow_test_scenes)
        settings = shield_grid(cfg.margins, cfg.turn_steps, cfg.held_turns, cfg.turn_rooms)
        policy = f"--policy.path={cfg.policy_path}" if cfg.policy_path else f"--policy={cfg.policy}"
        run = SweepRun((policy,), scenes, cfg.starts, cfg.time_limit_s, cfg.seed, cfg.workers)
        out = Path(cfg.output_dir)
        jobs = []  # a foreign run in a setting's folder is refused here, before any work
        for i, setting in enumerate(settings, 1):
            print(f"[{i}/{len(settings)}] {setting.label}", flush=True)
            job = setting_job(run, setting, out / setting.label)
            if job is None:
                print("  finished before: reused", flush=True)
            else:
                jobs.append(job)
    except ValueError as e:
        print(f"sweep_shield: error: {e}", file=sys.stderr)
        return 2
    try:
        with on_backend(cfg.backend, cfg.ray, cfg.workers):
            run_jobs(jobs, cfg.backend)
    except JobError as e:
        print(f"sweep_shield: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("sweep_shield: interrupted; the same command goes on", file=sys.stderr)
        return 130
    except RayBackendError as e:  # the cluster cannot be reached
        print(f"sweep_shield: error: {e}", file=sys.stderr)
        return 2
    results = collect(settings, out)
    write_outputs(results, run, out)
    print((out / SWEEP_MD).read_text())
    best = results[0].setting
    print(f"sweep_shield: chosen {best.label} (flags in {out / BEST_JSON}); on the test floors:")
    print(" ".join(["uav-eval", policy, *best.eval_flags()]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
