"""Evaluation results and their files: ``results.json``, ``results.csv``, ``episodes.csv``,
``results.md`` (tables laid out like the thesis's Tables 7.7-7.9)."""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from uav_lerobot.evaluation.config import EvalPlan
from uav_lerobot.evaluation.metrics import EpisodeRecord, GroupSummary, format_time, summarize
from uav_lerobot.evaluation.policies import seed_pools
from uav_lerobot.evaluation.visitation import VisitationMap

#: Name of the pooled group (all scenes of a policy) in the tables.
ALL_SCENES = "all"
RESULTS_JSON = "results.json"
RESULTS_CSV = "results.csv"
EPISODES_CSV = "episodes.csv"
RESULTS_MD = "results.md"
#: ``results.csv`` and ``episodes.csv`` name the coverage at ``t`` s ``coverage_at_<t>s``.
_COVERAGE_AT_PREFIX, _COVERAGE_AT_SUFFIX = "coverage_at_", "s"


@dataclass
class EvaluationResult:
    """What an evaluation produced: the plan, the episodes in job order and the visitation maps."""

    plan: EvalPlan
    records: list[EpisodeRecord]
    visitation: dict[tuple[str, str], VisitationMap] = field(default_factory=dict)
    complete: bool = True
    wall_time_s: float = 0.0

    @property
    def seed_pools(self) -> dict[str, list[str]]:
        """``{pooled name: labels}`` of the policies labelled as seeds (``<name>@<tag>``)."""
        return seed_pools([p.name for p in self.plan.policies])

    def summaries(self) -> dict[str, dict[str, GroupSummary]]:
        """Per policy: per scene (in plan order, only those with episodes) and pooled (``all``);
        after the last seed of a :attr:`seed_pools` name, that name over all its seeds."""
        out: dict[str, dict[str, GroupSummary]] = {}
        last_seed = {members[-1]: name for name, members in self.seed_pools.items()}
        for spec in self.plan.policies:
            out[spec.name] = self._groups({spec.name})
            if spec.name in last_seed:
                name = last_seed[spec.name]
                out[name] = self._groups(set(self.seed_pools[name]))
        return out

    def _groups(self, policies: set[str]) -> dict[str, GroupSummary]:
        mine = [r for r in self.records if r.policy in policies]
        groups = {}
        for scene in self.plan.scenes:
            episodes = [r for r in mine if r.scene == scene]
            if episodes:
                groups[scene] = summarize(episodes)
        if mine:
            groups[ALL_SCENES] = summarize(mine)
        return groups


def _package_version() -> str:
    try:
        return version("uav-lerobot")
    except PackageNotFoundError:
        return "unknown"


def relative_path(path: str, folder: Path) -> str:
    """``path`` (absolute, or relative to the working directory) relative to ``folder``, so a
    results file names the same files wherever its folder is copied with them."""
    return os.path.relpath(os.path.abspath(path), os.path.abspath(folder))


def recorded_path(results_json: Path, path: str) -> Path:
    """A path that ``results_json`` records, resolved (relative ones are to its folder)."""
    return (results_json.parent / path).resolve()


def _relative_config(config: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The configuration with its file paths (output and dataset folders, checkpoints,
    floor-plan files) relative to the output folder ``folder``."""
    out = dict(config)
    for key in ("output_dir", "record_root"):
        if out.get(key):
            out[key] = relative_path(out[key], folder)
    for key in ("scene", "scenes"):  # uav-eval's --scene (--scenes in older runs)
        if isinstance(out.get(key), str):
            out[key] = ",".join(
                relative_path(s, folder) if s.endswith((".yaml", ".yml")) else s
                for s in out[key].split(",")
            )
    policy = out.get("policy")
    if isinstance(policy, dict) and policy.get("path"):
        paths = policy["path"].split(",")
        out["policy"] = {**policy, "path": ",".join(relative_path(p, folder) for p in paths)}
    return out


def results_dict(result: EvaluationResult) -> dict[str, Any]:
    """The ``results.json`` document (schema in docs/evaluation.md); its paths are relative
    to the output folder."""
    plan = result.plan
    summaries = result.summaries()
    folder = plan.output_dir
    return {
        "format": "uav-eval/1",
        "uav_lerobot_version": _package_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "complete": result.complete,
        "wall_time_s": result.wall_time_s,
        "config": _relative_config(plan.config.to_dict(), folder),
        "policies": [
            {**asdict(p), "path": p.path and relative_path(p.path, folder)} for p in plan.policies
        ],
        "scenes": list(plan.scenes),
        "starts": {s: list(v) for s, v in plan.starts.items()},
        "coverage_times": [float(t) for t in plan.coverage_times],
        "results": {
            policy: {scene: s.to_dict() for scene, s in groups.items() if scene != ALL_SCENES}
            for policy, groups in summaries.items()
        },
        "overall": {
            policy: groups[ALL_SCENES].to_dict()
            for policy, groups in summaries.items()
            if ALL_SCENES in groups
        },
        **({"seed_pools": result.seed_pools} if result.seed_pools else {}),
        "episodes": [r.to_dict() for r in result.records],
    }


def coverage_at_column(t: str) -> str:
    """The csv column of the coverage at ``t`` seconds (a :func:`format_time` key):
    ``coverage_at_300s``."""
    return f"{_COVERAGE_AT_PREFIX}{t}{_COVERAGE_AT_SUFFIX}"


def coverage_at_time(column: str) -> float | None:
    """The time (s) of a :func:`coverage_at_column` name; ``None`` for any other name."""
    if not (column.startswith(_COVERAGE_AT_PREFIX) and column.endswith(_COVERAGE_AT_SUFFIX)):
        return None
    return float(column[len(_COVERAGE_AT_PREFIX) : -len(_COVERAGE_AT_SUFFIX)])


def _csv_row(policy: str, scene: str, s: GroupSummary) -> dict[str, Any]:
    d = s.to_dict()
    row: dict[str, Any] = {"policy": policy, "scene": scene}
    for key, value in d.items():
        if key == "coverage_at":
            row.update({coverage_at_column(t): v for t, v in value.items()})
        elif isinstance(value, list):
            row[f"{key}_low"], row[f"{key}_high"] = value
        else:
            row[key] = value
    return row


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    fields = list(dict.fromkeys(k for row in rows for k in row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)


def _episode_row(r: EpisodeRecord) -> dict[str, Any]:
    d = r.to_dict()
    x, y, yaw = d.pop("start_pose")
    at = d.pop("coverage_at")
    return {**d, "start_x": x, "start_y": y, "start_yaw": yaw} | {
        coverage_at_column(t): v for t, v in at.items()
    }


def write_episodes_csv(records: Sequence[EpisodeRecord], path: Path) -> None:
    """Write ``episodes.csv``: one row per episode, the start pose and coverage-at times as
    columns (``start_x``, ``coverage_at_300s``, ...), and ``time_to_goal_s`` for episodes
    flown past the goal (empty for one that never reached it)."""
    _write_csv(path, [_episode_row(r) for r in records])


def _optional_int(text: str) -> int | None:
    return int(text) if text else None


def _optional_float(text: str) -> float | None:
    return float(text) if text else None


def _record_from_row(row: dict[str, str]) -> EpisodeRecord:
    times = {k: coverage_at_time(k) for k in row}
    coverage_at = {t: float(row[k]) for k, t in times.items() if t is not None}
    return EpisodeRecord(
        policy=row["policy"],
        scene=row["scene"],
        start_index=int(row["start_index"]),
        start_pose=(float(row["start_x"]), float(row["start_y"]), float(row["start_yaw"])),
        seed=int(row["seed"]),
        coverage=float(row["coverage"]),
        time_s=float(row["time_s"]),
        collided=row["collided"] == "True",
        success=row["success"] == "True",
        steps=int(row["steps"]),
        episode_return=float(row["return"]),
        rooms_entered=int(row["rooms_entered"]),
        termination=row["termination"],
        coverage_at=coverage_at,
        auc=float(row["auc"]),
        shield_interventions=_optional_int(row.get("shield_interventions", "")),
        stalled_s=float(row.get("stalled_s") or 0.0),
        past_goal="time_to_goal_s" in row,
        time_to_goal_s=_optional_float(row.get("time_to_goal_s", "")),
    )


def read_episodes_csv(path: str | Path) -> list[EpisodeRecord]:
    """The episodes of an ``episodes.csv`` written by ``uav-eval``, in file order (the inverse
    of :func:`write_episodes_csv`)."""
    with Path(path).open(newline="") as f:
        return [_record_from_row(row) for row in csv.DictReader(f)]


def _pm(mean: float, std: float) -> str:
    return f"{mean:.1f} ± {std:.1f}"


def _ci(ci: tuple[float, float]) -> str:
    return f"[{ci[0]:.1f}, {ci[1]:.1f}]"


def markdown_report(result: EvaluationResult) -> str:
    """``results.md``: the thesis-style table, then coverage over time and 95 % intervals."""
    plan, c = result.plan, result.plan.config
    summaries = result.summaries()
    scenes = [*plan.scenes, ALL_SCENES] if len(plan.scenes) > 1 else list(plan.scenes)
    n_starts = ", ".join(f"{s}: {len(v)}" for s, v in plan.starts.items())
    lines = [
        "# uav-eval results",
        "",
        f"Policies: {', '.join(p.name for p in plan.policies)}. Scenes: {', '.join(plan.scenes)}. "
        f"Starts per scene: {n_starts}. Time limit {c.time_limit_s:g} s, controller "
        f"{c.controller}, {c.hull} hull, seed {c.seed}. {len(result.records)} episodes in "
        f"{result.wall_time_s:.0f} s wall time.",
        "",
    ]
    for name, members in result.seed_pools.items():
        lines += [f"{name} pools the episodes of its seeds {', '.join(members)}.", ""]
    if not result.complete:
        lines += ["**Interrupted: partial results (not every episode ran).**", ""]
    header = "| algorithm | scene | coverage % | time s | collision % | success % |"
    if c.continue_past_goal:
        lines += [
            "Mean ± std over episodes, flown on past 80 % coverage to a collision or the time "
            "limit; success = coverage reached 80 %, time to 80 % over the episodes that did.",
            "",
            header + " time to 80 % s |",
            "|---|---|---|---|---|---|---|",
        ]
    else:
        lines += [
            "Mean ± std over episodes; success = final coverage >= 80 %.",
            "",
            header,
            "|---|---|---|---|---|---|",
        ]
    pools = result.seed_pools
    named = {p: f"{p} (pooled, {len(pools[p])} seeds)" if p in pools else p for p in summaries}
    rows = [
        (scene, named[p], summaries[p][scene])
        for scene in scenes
        for p in summaries
        if scene in summaries[p]
    ]
    for scene, policy, s in rows:
        line = (
            f"| {policy} | {scene} | {_pm(s.coverage.mean, s.coverage.std)} | "
            f"{_pm(s.time.mean, s.time.std)} | {s.collision.rate:.1f} | {s.success.rate:.1f} |"
        )
        if c.continue_past_goal:
            goal = s.time_to_goal
            line += f" {_pm(goal.mean, goal.std) if goal else '-'} |"
        lines.append(line)
    times = [format_time(t) for t in plan.coverage_times]
    lines += [
        "",
        "## Coverage over time and 95 % confidence intervals",
        "",
        "Coverage % at each time (an ended episode keeps its final coverage); AUC = coverage "
        "averaged over [0, time limit]. Intervals: mean ± 1.96 std/√n, Wilson for rates.",
        "",
        "| algorithm | scene | n | "
        + " | ".join(f"cov @ {t} s" for t in times)
        + " | AUC % | coverage CI | time CI | collision CI | success CI |",
        "|---|---|---|" + "---|" * (len(times) + 5),
    ]
    for scene, policy, s in rows:
        at = " | ".join(f"{s.coverage_at[t]:.1f}" for t in plan.coverage_times)
        lines.append(
            f"| {policy} | {scene} | {s.n_episodes} | {at} | {s.auc.mean:.1f} | "
            f"{_ci(s.coverage.ci95)} | {_ci(s.time.ci95)} | {_ci(s.collision.ci95)} | "
            f"{_ci(s.success.ci95)} |"
        )
    return "\n".join(lines) + "\n"


def write_reports(result: EvaluationResult, output_dir: Path) -> list[Path]:
    """Write ``results.json``, ``results.csv``, ``episodes.csv`` and ``results.md``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    paths = [output_dir / n for n in (RESULTS_JSON, RESULTS_CSV, EPISODES_CSV, RESULTS_MD)]
    paths[0].write_text(json.dumps(results_dict(result), indent=2) + "\n")
    summaries = result.summaries()
    _write_csv(
        paths[1],
        [_csv_row(p, scene, s) for p, groups in summaries.items() for scene, s in groups.items()],
    )
    write_episodes_csv(result.records, paths[2])
    paths[3].write_text(markdown_report(result))
    return paths
