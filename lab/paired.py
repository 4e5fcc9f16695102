"""Start-for-start comparison of evaluation runs (two checkpoints, two seeds, two shields).

``uav-eval`` gives every (scene, start) the same episode seed in every run, so two runs over the
same starts can be paired: which starts one run succeeds on and the other fails, and the mean of
the per-start differences of a metric with its 95 % interval (``mean +- 1.96 SE``), much tighter
than comparing two independent means. A side may pool several runs (one per training seed, say);
its i-th run is paired with the other side's i-th run.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from uav_lerobot.evaluation.metrics import (
    EpisodeRecord,
    GroupSummary,
    MeanStat,
    format_time,
    mean_stat,
    summarize,
)
from uav_lerobot.evaluation.report import (
    EPISODES_CSV,
    coverage_at_column,
    coverage_at_time,
    read_episodes_csv,
)

#: Metrics compared by default: final coverage, coverage-time AUC, coverage at 300 s (%).
DEFAULT_METRICS: tuple[str, ...] = ("coverage", "auc", "coverage_at_300s")

#: A start within a side: (run index, scene, start index).
StartKey = tuple[int, str, int]


@dataclass(frozen=True)
class RunSummary:
    """One side's episodes: pooled and per-scene metrics and the median time of a success."""

    label: str
    overall: GroupSummary
    by_scene: dict[str, GroupSummary]
    median_success_time_s: float | None


@dataclass(frozen=True)
class PairedComparison:
    """``other`` minus ``base`` over the starts both sides ran."""

    n_pairs: int
    gained: dict[str, int]  # per scene: starts ``other`` succeeds on and ``base`` fails
    lost: dict[str, int]  # per scene: starts ``base`` succeeds on and ``other`` fails
    both_failed: int
    differences: dict[str, MeanStat]  # metric -> mean per-start difference and its interval


def load_run(path: str | Path) -> list[EpisodeRecord]:
    """The episodes of one ``uav-eval`` run of one policy: its output folder or its
    ``episodes.csv``; several joined with ``+`` are parts of one run (one run's scenes split
    over several ``uav-eval`` calls). Raises ``ValueError`` for a missing file or a run of
    several policies."""
    records = []
    for part in str(path).split("+"):
        p = Path(part)
        csv_path = p / EPISODES_CSV if p.is_dir() else p
        if not csv_path.is_file():
            raise ValueError(f"{part}: no {EPISODES_CSV} (pass a uav-eval output folder or file)")
        episodes = read_episodes_csv(csv_path)
        if not episodes:
            raise ValueError(f"{csv_path}: no episode")
        records += episodes
    policies = sorted({r.policy for r in records})
    if len(policies) > 1:
        raise ValueError(f"{path} holds several policies ({', '.join(policies)}); pass one")
    return records


def metric_value(record: EpisodeRecord, metric: str) -> float:
    """A per-episode metric by name: ``coverage``, ``auc``, ``time_s``, ``return``,
    ``success`` (0 or 100) or ``coverage_at_<t>s``."""
    if metric == "success":
        return 100.0 if record.success else 0.0
    if metric == "return":
        return record.episode_return
    if metric in ("coverage", "auc", "time_s"):
        return float(getattr(record, metric))
    t = coverage_at_time(metric)
    if t is not None:
        if t not in record.coverage_at:
            known = ", ".join(
                coverage_at_column(format_time(k)) for k in sorted(record.coverage_at)
            )
            raise ValueError(f"{metric}: the runs report coverage at {known}")
        return record.coverage_at[t]
    raise ValueError(
        f"unknown metric {metric!r}: coverage, auc, time_s, return, success, coverage_at_<t>s"
    )


def summarize_side(label: str, runs: Sequence[Sequence[EpisodeRecord]]) -> RunSummary:
    """Pooled and per-scene metrics of all episodes of ``runs``."""
    records = [r for run in runs for r in run]
    scenes = list(dict.fromkeys(r.scene for r in records))
    times = [r.time_s for r in records if r.success]
    return RunSummary(
        label=label,
        overall=summarize(records),
        by_scene={s: summarize([r for r in records if r.scene == s]) for s in scenes},
        median_success_time_s=statistics.median(times) if times else None,
    )


def _keyed(runs: Sequence[Sequence[EpisodeRecord]]) -> dict[StartKey, EpisodeRecord]:
    out: dict[StartKey, EpisodeRecord] = {}
    for i, run in enumerate(runs):
        for r in run:
            key = (i, r.scene, r.start_index)
            if key in out:
                raise ValueError(f"run {i + 1}: {r.scene} start {r.start_index} appears twice")
            out[key] = r
    return out


def pair_runs(
    base: Sequence[Sequence[EpisodeRecord]], other: Sequence[Sequence[EpisodeRecord]]
) -> list[tuple[EpisodeRecord, EpisodeRecord]]:
    """Pairs of episodes from the same start: the i-th run of ``base`` with the i-th of
    ``other``, over the (scene, start) both ran. Raises ``ValueError`` when the sides have
    different numbers of runs, share no start, or a shared start differs (pose or seed)."""
    if len(base) != len(other):
        raise ValueError(f"pair runs one to one: {len(base)} base runs, {len(other)} other runs")
    a, b = _keyed(base), _keyed(other)
    pairs = []
    for key in sorted(a.keys() & b.keys()):
        x, y = a[key], b[key]
        if x.seed != y.seed or x.start_pose != y.start_pose:
            raise ValueError(
                f"{key[1]} start {key[2]} (run {key[0] + 1}) is not the same start in both: "
                f"seed {x.seed} vs {y.seed}, pose {x.start_pose} vs {y.start_pose} "
                "(were both runs made with the same uav-eval --seed?)"
            )
        pairs.append((x, y))
    if not pairs:
        raise ValueError("the two sides share no (scene, start)")
    return pairs


def compare_paired(
    pairs: Sequence[tuple[EpisodeRecord, EpisodeRecord]],
    metrics: Sequence[str] = DEFAULT_METRICS,
) -> PairedComparison:
    """Successes gained and lost per scene and the paired differences (other minus base)."""
    gained: dict[str, int] = {}
    lost: dict[str, int] = {}
    for x, y in pairs:
        if y.success and not x.success:
            gained[x.scene] = gained.get(x.scene, 0) + 1
        if x.success and not y.success:
            lost[x.scene] = lost.get(x.scene, 0) + 1
    return PairedComparison(
        n_pairs=len(pairs),
        gained=gained,
        lost=lost,
        both_failed=sum(not x.success and not y.success for x, y in pairs),
        differences={
            m: mean_stat([metric_value(y, m) - metric_value(x, m) for x, y in pairs])
            for m in metrics
        },
    )


def _success_cell(s: GroupSummary) -> str:
    lo, hi = s.success.ci95
    k = round(s.success.rate * s.n_episodes / 100)
    return f"{s.success.rate:.1f} % ({k}/{s.n_episodes}) [{lo:.1f}, {hi:.1f}]"


def _by_scene(summary: RunSummary, value: Callable[[GroupSummary], float]) -> str:
    return " / ".join(f"{value(s):.1f}" for s in summary.by_scene.values())


def _counts(per_scene: dict[str, int], scenes: Sequence[str]) -> str:
    total = sum(per_scene.values())
    parts = [f"{s} {per_scene[s]}" for s in scenes if per_scene.get(s)]
    return f"{total}" + (f" ({', '.join(parts)})" if parts and len(scenes) > 1 else "")


def markdown_comparison(base: RunSummary, other: RunSummary, paired: PairedComparison) -> str:
    """The two sides' metrics and their paired comparison as markdown tables."""
    scenes = list(dict.fromkeys([*base.by_scene, *other.by_scene]))
    lines = [
        f"| run | episodes | success, all (95 % CI) | success % ({' / '.join(scenes)}) "
        "| coverage % (the same scenes) | AUC % | collisions % | median time of a success |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for side in (base, other):
        median = side.median_success_time_s
        lines.append(
            f"| {side.label} | {side.overall.n_episodes} | {_success_cell(side.overall)} "
            f"| {_by_scene(side, lambda s: s.success.rate)} "
            f"| {_by_scene(side, lambda s: s.coverage.mean)} "
            f"| {side.overall.auc.mean:.1f} | {side.overall.collision.rate:.1f} "
            f"| {'-' if median is None else f'{median:.0f} s'} |"
        )
    metric_names = list(paired.differences)
    lines += [
        "",
        f"Paired over {paired.n_pairs} starts, {other.label} minus {base.label} "
        "(mean per-start difference in points, 95 % interval):",
        "",
        "| successes gained | successes lost | failed in both | " + " | ".join(metric_names) + " |",
        "|---|---|---|" + "---|" * len(metric_names),
        f"| +{_counts(paired.gained, scenes)} | −{_counts(paired.lost, scenes)} "
        f"| {paired.both_failed} | "
        + " | ".join(
            f"{d.mean:+.1f} [{d.ci95[0]:+.1f}, {d.ci95[1]:+.1f}]"
            for d in paired.differences.values()
        )
        + " |",
    ]
    return "\n".join(lines) + "\n"
