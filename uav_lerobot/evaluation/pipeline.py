"""The evaluation pipeline: run a plan's episodes, aggregate them, write every output file."""

from __future__ import annotations

import contextlib
import re
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from uav_lerobot.data.recorder import DatasetRecorder
from uav_lerobot.evaluation.config import EvalConfig, EvalPlan
from uav_lerobot.evaluation.journal import JOURNAL, EpisodeJournal, journal_key
from uav_lerobot.evaluation.plots import coverage_bar_chart, visitation_figure
from uav_lerobot.evaluation.report import ALL_SCENES, EvaluationResult, write_reports
from uav_lerobot.evaluation.runner import EpisodeOutput, Executor, local_executor, run_jobs
from uav_lerobot.evaluation.visitation import VisitationMap
from uav_lerobot.scenes.catalog import load_scene
from uav_lerobot.scenes.render import write_png

COVERAGE_PNG = "coverage_by_scene.png"
VISITATION_DIR = "visitation"


def visitation_filename(policy: str, scene: str) -> str:
    """File name (under ``visitation/``) of a policy's average visitation map on a scene."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", f"{policy}__{scene}").strip("-")
    return f"{safe}.png"


def collect(
    plan: EvalPlan, outputs: Sequence[EpisodeOutput], complete: bool, wall_time_s: float
) -> EvaluationResult:
    """Gather finished episodes (in job order) into records and visitation maps."""
    maps: dict[tuple[str, str], VisitationMap] = {}
    for out in outputs:
        key = (out.record.policy, out.record.scene)
        vmap = maps.setdefault(key, VisitationMap(out.grid_spec))
        vmap.add(out.visited.unpack(), out.observed.unpack(), out.record.start_pose)
    return EvaluationResult(
        plan=plan,
        records=[o.record for o in outputs],
        visitation=maps,
        complete=complete,
        wall_time_s=wall_time_s,
    )


@contextlib.contextmanager
def _recorder(plan: EvalPlan) -> Iterator[DatasetRecorder | None]:
    if plan.record_root is None:
        yield None
        return
    cfg = plan.config
    assert cfg.record_repo_id is not None
    with DatasetRecorder(cfg.record_repo_id, plan.record_root, resume=cfg.record_resume) as rec:
        yield rec


def save_recording(recorder: DatasetRecorder, out: EpisodeOutput) -> int:
    """Commit an episode's frames as the recorder's next episode, with provenance and outcome."""
    if out.recording is None:
        raise ValueError("the episode was run without recording")
    for frame in out.recording.frames:
        recorder.add_frame(frame)
    r = out.record
    return recorder.save_episode(
        {
            **out.recording.provenance,
            "steps": r.steps,
            "final_coverage": round(r.coverage / 100.0, 6),
            "end": "truncated" if r.termination == "timeout" else "terminated",
            "success": r.success,
            "collided": r.collided,
            "rooms_entered": r.rooms_entered,
            "pilot": r.policy,
        }
    )


@contextlib.contextmanager
def open_executor(cfg: EvalConfig) -> Iterator[Executor]:
    """The executor of ``--backend``: ``local`` (``--workers`` processes) or ``ray`` (connected
    on entry, :class:`~uav_lerobot.ray_cluster.RayBackendError` if it cannot be)."""
    if cfg.backend == "ray":
        from uav_lerobot.evaluation.ray_backend import ray_executor

        with ray_executor(cfg.ray, local_cpus=cfg.workers) as execute:
            yield execute
    else:
        yield local_executor(cfg.workers)


def evaluate(plan: EvalPlan, executor: Executor | None = None) -> EvaluationResult:
    """Run every episode of ``plan`` on ``executor`` (default: the plan's ``--backend``, from
    :func:`open_executor`) and aggregate.

    The backend is reached first, so a cluster that does not answer leaves nothing written.
    Each finished episode goes into the output folder's journal as it comes; with
    ``--resume`` the episodes already there are taken from it and only the rest run. With
    recording, every rollout is committed to the dataset in job order as it comes.
    After Ctrl-C the result holds the episodes that finished and ``complete`` is False.
    """
    if executor is not None:
        return _evaluate(plan, executor)
    with open_executor(plan.config) as opened:
        return _evaluate(plan, opened)


def _evaluate(plan: EvalPlan, executor: Executor) -> EvaluationResult:
    start = time.perf_counter()
    settings, jobs = plan.run_settings(), plan.jobs
    journal = EpisodeJournal(
        plan.output_dir / JOURNAL, journal_key(settings, jobs), resume=plan.config.resume
    )
    finished = {out.job for out in journal.done}
    todo = [job for job in jobs if job not in finished]
    if finished:
        print(
            f"uav-eval: going on from {len(finished)} of {len(jobs)} episodes in {journal.path}",
            file=sys.stderr,
        )

    def wall_time_s() -> float:
        return journal.elapsed_s + time.perf_counter() - start

    with _recorder(plan) as recorder:

        def on_output(out: EpisodeOutput) -> None:
            if recorder is not None:
                save_recording(recorder, out)
            journal.append(out, wall_time_s())

        outputs, complete = run_jobs(
            settings,
            todo,
            executor,
            progress=plan.config.progress,
            on_output=on_output,
            ordered=recorder is not None,
        )
    order = {job: i for i, job in enumerate(jobs)}
    merged = sorted([*journal.done, *outputs], key=lambda out: order[out.job])
    return collect(plan, merged, complete, wall_time_s())


def write_figures(result: EvaluationResult, output_dir: Path) -> list[Path]:
    """Write ``coverage_by_scene.png`` and ``visitation/<policy>__<scene>.png`` files."""
    output_dir.mkdir(parents=True, exist_ok=True)
    summaries = result.summaries()
    coverage = {
        policy: {
            scene: (s.coverage.mean, s.coverage.std)
            for scene, s in groups.items()
            if scene != ALL_SCENES
        }
        for policy, groups in summaries.items()
    }
    n = len(result.records)
    chart = coverage_bar_chart(
        coverage,
        result.plan.scenes,
        title=f"Area coverage per scene, mean +/- std ({n} episodes)",
    )
    paths = [output_dir / COVERAGE_PNG]
    write_png(chart, str(paths[0]))
    (output_dir / VISITATION_DIR).mkdir(exist_ok=True)
    for (policy, scene), vmap in result.visitation.items():
        title = f"{policy} on {scene}: average over {vmap.n_episodes} episodes"
        path = output_dir / VISITATION_DIR / visitation_filename(policy, scene)
        plan = load_scene(result.plan.scene_files.get(scene, scene))
        write_png(visitation_figure(plan, vmap, title), str(path))
        paths.append(path)
    return paths


def write_outputs(result: EvaluationResult) -> list[Path]:
    """Write the reports and figures into the plan's output folder; return the files."""
    out = result.plan.output_dir
    return write_reports(result, out) + write_figures(result, out)
