"""Choose a ``uav-finetune`` run's checkpoint on validation floors.

Usage::

    python lab/select_checkpoint.py --run_dir=outputs/bc_sac --eval_flags=--shield.margin=0.1
    python lab/select_checkpoint.py --run_dir=/shared/bc_sac --backend=ray --ray.address=auto

Evaluates every saved checkpoint of the run (``RUN/checkpoints/<env steps>/pretrained_model``)
with the real ``uav-eval`` on ``--scenes`` (default ``gen:301``..``gen:324``, floors no training
run uses) into ``OUTPUT/<env steps>/``, one job per checkpoint (one Ray task each with
``--backend=ray``), and picks the best by the rule of uav-finetune's own best checkpoint: most
successes, then fewest collisions, then most coverage (the earlier checkpoint on a tie).
Writes ``selection.csv`` (best first) and ``best.json`` (its env steps and path). A finished
evaluation is reused; one cut off goes on from its journal; an output folder holding a
selection with other settings is refused. Test floors are refused unless
``--allow_test_scenes=true``.
"""

from __future__ import annotations

import csv
import json
import shlex
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from lab.jobs import Job, JobError, on_backend, run_jobs
from lab.paired import RunSummary, load_run, summarize_side
from lab.shield_sweep import VALIDATION_SCENES, check_scenes, exact_text
from uav_lerobot.cli_args import comma_list
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.evaluation.journal import resume_flags
from uav_lerobot.ray_cluster import RayArgs, RayBackendError, check_backend

CHECKPOINT_RULE = "most successes, then fewest collisions, then most coverage"
SETTINGS_JSON = "selection_settings.json"
SELECTION_CSV = "selection.csv"
BEST_JSON = "best.json"


@dataclass
class SelectConfig:
    """lab/select_checkpoint.py: every checkpoint of a uav-finetune run evaluated with uav-eval
    on validation floors; the best has the most successes, then the fewest collisions, then
    the most coverage."""

    # uav-finetune's --output_dir: its checkpoints/<env steps>/pretrained_model are evaluated.
    run_dir: str | None = None
    # Comma-separated validation floors.
    scenes: str = ",".join(VALIDATION_SCENES)
    # Starts per floor (evenly spread, as uav-eval --starts).
    starts: int = 5
    # Episode time limit (s of sim time).
    time_limit_s: float = TIME_LIMIT_S
    # uav-eval's base seed (the same for every checkpoint, so the runs pair start for start).
    seed: int = 0
    # More uav-eval flags for every checkpoint, space-separated (e.g. the shield the policy
    # flies through: --shield.margin=0.1).
    eval_flags: str = ""
    # uav-eval worker processes (with --backend=ray: the CPUs each checkpoint's task asks for,
    # and of a Ray started on this machine).
    workers: int = 2
    # Where each checkpoint's run (OUTPUT/<env steps>/), selection.csv and best.json go
    # (default RUN_DIR/checkpoint_selection).
    output_dir: str | None = None
    # Allow test floors among --scenes (the chosen checkpoint's results there would then be
    # optimistic).
    allow_test_scenes: bool = False
    # Where the checkpoints' uav-eval runs go: local (one after another) or ray (one Ray task
    # each, all at once, on the cluster of --ray.address; the run and output folders must be
    # on a filesystem every node shares). The outputs are the same either way.
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)


@dataclass(frozen=True)
class Selection:
    """What every checkpoint's ``uav-eval`` run shares."""

    scenes: tuple[str, ...]
    starts: int
    time_limit_s: float
    seed: int
    eval_flags: tuple[str, ...]

    def job(self, checkpoint: Path, out: Path, workers: int) -> Job:
        """The ``uav-eval`` job of ``checkpoint`` into ``out`` (marker ``out/../.<name>.done``,
        log ``out/../<name>.log``)."""
        cmd = [
            Path(sys.executable).parent / "uav-eval",
            f"--policy.path={checkpoint}",
            *self.eval_flags,
            f"--scene={','.join(self.scenes)}",
            f"--starts={self.starts}",
            f"--time_limit_s={exact_text(self.time_limit_s)}",
            f"--seed={self.seed}",
            f"--workers={workers}",
            "--progress=false",
            *resume_flags(out),
            f"--output_dir={out}",
        ]
        return Job.of(
            cmd, out.parent / f"{out.name}.log", out.parent / f".{out.name}.done", workers
        )


def checkpoints(run_dir: Path) -> dict[int, Path]:
    """Env steps -> ``pretrained_model/`` of every saved checkpoint of a ``uav-finetune`` run,
    in training order; raises ``ValueError`` when there is none."""
    root = run_dir / "checkpoints"
    found = {
        int(d.name): d / "pretrained_model"
        for d in (sorted(root.iterdir()) if root.is_dir() else [])
        if d.name.isdigit() and (d / "pretrained_model").is_dir()
    }
    if not found:
        raise ValueError(f"{root} holds no checkpoints/<env steps>/pretrained_model")
    return dict(sorted(found.items()))


def checkpoint_key(summary: RunSummary) -> tuple[float, float, float]:
    """The order of :data:`CHECKPOINT_RULE` (larger is better), uav-finetune's own ranking."""
    o = summary.overall
    return (o.success.rate, -o.collision.rate, o.coverage.mean)


def rank(found: dict[int, Path], out: Path) -> list[tuple[int, RunSummary]]:
    """Each checkpoint's summary from its run in ``out/<env steps>``, the best first (the
    earlier checkpoint on a tie)."""
    summaries = [
        (steps, summarize_side(str(steps), [load_run(out / str(steps))])) for steps in found
    ]
    return sorted(summaries, key=lambda s: checkpoint_key(s[1]), reverse=True)


def write_outputs(
    ranked: Sequence[tuple[int, RunSummary]],
    found: dict[int, Path],
    selection: Selection,
    out: Path,
) -> Path:
    """``selection.csv`` (best first) and ``best.json`` into ``out``; the path of ``best.json``."""
    rows = []
    for steps, summary in ranked:
        o = summary.overall
        rows.append(
            {
                "env_steps": steps,
                "n_episodes": o.n_episodes,
                "success_rate": round(o.success.rate, 2),
                "collision_rate": round(o.collision.rate, 2),
                "coverage_mean": round(o.coverage.mean, 2),
                "auc": round(o.auc.mean, 2),
                "checkpoint": str(found[steps]),
            }
        )
    with (out / SELECTION_CSV).open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    best = {**rows[0], "rule": CHECKPOINT_RULE, **asdict(selection)}
    (out / BEST_JSON).write_text(json.dumps(best, indent=2) + "\n")
    return out / BEST_JSON


def _check_settings(selection: Selection, out: Path) -> None:
    """Record ``selection`` in ``out``, or refuse a folder holding a selection with others."""
    path = out / SETTINGS_JSON
    mine = json.loads(json.dumps(asdict(selection)))
    if path.is_file():
        theirs = json.loads(path.read_text())
        differing = [k for k in mine if theirs.get(k) != mine[k]]
        if differing:
            raise ValueError(
                f"{out} holds a selection with other settings (its {', '.join(differing)} "
                "differ): remove it or choose another --output_dir"
            )
        return
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(mine, indent=2) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Evaluate the checkpoints and write the choice; exit 2 on bad flags or an unreachable
    cluster, 1 if an evaluation fails, 130 on Ctrl-C."""
    from uav_lerobot.cli_args import parse_config

    args = sys.argv[1:] if argv is None else argv
    cfg = parse_config(SelectConfig, args, prog="select_checkpoint.py")
    try:
        if cfg.run_dir is None:
            raise ValueError("give --run_dir (uav-finetune's --output_dir)")
        if cfg.starts < 1 or cfg.workers < 1 or not cfg.time_limit_s > 0:
            raise ValueError("--starts and --workers must be >= 1, --time_limit_s > 0")
        check_backend(cfg.backend, cfg.ray)
        scenes = tuple(comma_list(cfg.scenes))
        check_scenes(scenes, cfg.allow_test_scenes)
        run_dir = Path(cfg.run_dir).absolute()
        found = checkpoints(run_dir)
        out = (
            Path(cfg.output_dir).absolute() if cfg.output_dir else run_dir / "checkpoint_selection"
        )
        flags = tuple(shlex.split(cfg.eval_flags))
        selection = Selection(scenes, cfg.starts, cfg.time_limit_s, cfg.seed, flags)
        _check_settings(selection, out)
    except ValueError as e:
        print(f"select_checkpoint: error: {e}", file=sys.stderr)
        return 2
    jobs = [selection.job(path, out / str(steps), cfg.workers) for steps, path in found.items()]
    try:
        with on_backend(cfg.backend, cfg.ray, cfg.workers):
            run_jobs(jobs, cfg.backend)
    except JobError as e:
        print(f"select_checkpoint: {e}", file=sys.stderr)
        return 1
    except RayBackendError as e:  # the cluster cannot be reached
        print(f"select_checkpoint: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("select_checkpoint: interrupted; the same command goes on", file=sys.stderr)
        return 130
    ranked = rank(found, out)
    best = write_outputs(ranked, found, selection, out)
    print((out / SELECTION_CSV).read_text(), end="")
    steps = ranked[0][0]
    print(f"select_checkpoint: chosen the checkpoint at {steps} env steps ({CHECKPOINT_RULE}):")
    print(f"  {found[steps]} (in {best})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
