"""The reproduction's report: our ``uav-eval`` results next to the thesis's (Tables 7.1-7.9).

Scenes pair by position: our ``test_A``, ``test_B``, ``test_C`` with the thesis's A, B, C (its
scenes were Isaac Sim offices; ours are different floors, so compare orderings and magnitudes).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2

from lab.shield_sweep import SELECTION_RULE, SWEEP_MD, read_best
from uav_lerobot.evaluation.metrics import spearman_rho
from uav_lerobot.evaluation.plots import coverage_bar_chart
from uav_lerobot.evaluation.report import recorded_path
from uav_lerobot.rl.curves import curves_figure, read_rows

THESIS = json.loads((Path(__file__).with_name("thesis_results.json")).read_text())
THESIS_SCENES = {"test_A": "A", "test_B": "B", "test_C": "C"}


def _write_png(path: Path, image: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))


def write_learning_curves(runs: Mapping[str, Path], png: Path) -> None:
    """One figure of the runs' ``curves.csv`` (those that exist), one line per run."""
    rows = {name: read_rows(path) for name, path in runs.items() if path.exists()}
    if rows:
        _write_png(png, curves_figure(rows))


def _results(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def _by_path(results: dict[str, Any], path: Path) -> dict[str, str]:
    """Policy label in ``results`` (read from ``path``) for each checkpoint path (and the
    baselines by name)."""
    out = {}
    for policy in results["policies"]:
        key = str(recorded_path(path, policy["path"])) if policy.get("path") else policy["name"]
        out[key] = policy["name"]
    return out


def _cell(summary: Mapping[str, Any]) -> str:
    return (
        f"{summary['coverage_mean']:.1f} ± {summary['coverage_std']:.1f} | "
        f"{summary['time_mean']:.0f} ± {summary['time_std']:.0f} | "
        f"{summary['collision_rate']:.1f} | {summary['success_rate']:.1f}"
    )


def _thesis_row(table: str, setting: str, scene: str) -> Mapping[str, Any] | None:
    """The thesis's figures for ``setting`` on the scene paired with ours, if it has them."""
    for row in THESIS[table]:
        if row["setting"] == setting and row["scene"] == THESIS_SCENES.get(scene):
            return row
    return None


def _thesis_cell(table: str, setting: str, scene: str) -> str:
    row = _thesis_row(table, setting, scene)
    if row is None:
        return "- | - | -"
    cov = row["coverage"]
    spread = f" ± {cov[1]:.1f}" if cov[1] is not None else ""
    return f"{cov[0]:.1f}{spread} | {row['collision_rate']:.1f} | {row['success_rate']:.1f}"


def _rho(x: Sequence[float], y: Sequence[float]) -> str:
    rho = spearman_rho(x, y)
    return "undefined (one side is constant)" if math.isnan(rho) else f"{rho:.2f}"


def _ordering_note(
    table: str, chart: Mapping[str, Mapping[str, tuple[float, float]]], by_count: bool = False
) -> str:
    """Ours and the thesis's ordering of the settings by mean coverage over the paired scenes,
    and Spearman's rho between them (and, ``by_count``, of coverage with the setting as a
    number); empty when fewer than three settings have the thesis's figures."""
    ours, theirs = {}, {}
    for setting, per_scene in chart.items():
        scenes = sorted(s for s in per_scene if s in THESIS_SCENES)
        rows = [_thesis_row(table, setting, s) for s in scenes]
        if scenes and all(r is not None for r in rows):
            ours[setting] = sum(per_scene[s][0] for s in scenes) / len(scenes)
            theirs[setting] = sum(r["coverage"][0] for r in rows if r is not None) / len(rows)
    if len(ours) < 3:
        return ""
    settings = list(ours)

    def order(cov: Mapping[str, float]) -> str:
        return " > ".join(sorted(settings, key=lambda s: -cov[s]))

    ours_cov, theirs_cov = [ours[s] for s in settings], [theirs[s] for s in settings]
    note = (
        f"Ordered by mean coverage over the paired scenes: ours {order(ours)}; the thesis's "
        f"{order(theirs)}. Spearman's rho between the two: {_rho(ours_cov, theirs_cov)} "
        f"({len(settings)} settings)"
    )
    if by_count:
        counts = [float(s) for s in settings]
        note += (
            f"; of coverage with the number: ours {_rho(counts, ours_cov)}, the thesis's "
            f"{_rho(counts, theirs_cov)}"
        )
    return note + ".\n\n"


_HEADER = (
    "| {what} | scene | coverage % | time s | collision % | success % | thesis coverage % | "
    "thesis collision % | thesis success % |\n|---|---|---|---|---|---|---|---|---|\n"
)


def _table(
    title: str,
    command: str,
    what: str,
    thesis_table: str,
    rows: Sequence[tuple[str, str, Mapping[str, Any], str]],
) -> str:
    lines = [f"## {title}\n\n", f"`{command}`\n\n", _HEADER.format(what=what)]
    for setting, scene, summary, thesis_setting in rows:
        lines.append(
            f"| {setting} | {scene} | {_cell(summary)} | "
            f"{_thesis_cell(thesis_table, thesis_setting, scene)} |\n"
        )
    return "".join(lines) + "\n"


def _single_policy_rows(
    evals: Mapping[str, Path], thesis_settings: Mapping[str, str] | None = None
) -> tuple[
    list[tuple[str, str, Mapping[str, Any], str]], dict[str, dict[str, tuple[float, float]]]
]:
    """Table rows and chart bars of one-policy evaluations ``{setting: results.json}`` that
    exist; each row's thesis setting is ``thesis_settings[setting]`` (default: the setting)."""
    rows, chart = [], {}
    for setting, path in evals.items():
        results = _results(path)
        if results is None:
            continue
        per_scene = next(iter(results["results"].values()))
        thesis = setting if thesis_settings is None else thesis_settings.get(setting, "-")
        for scene in results["scenes"]:
            rows.append((setting, scene, per_scene[scene], thesis))
        chart[setting] = {
            s: (per_scene[s]["coverage_mean"], per_scene[s]["coverage_std"])
            for s in results["scenes"]
        }
    return rows, chart


#: The headline's policies by their results.json labels, with the thesis's settings.
_HEADLINE = {
    "bc_sac": ("BC+SAC", "BC + SAC, continuous"),
    "sac": ("SAC", "SAC, continuous"),
    "bc": ("BC", "-"),
    "frontier": ("frontier expert", "-"),
    "smooth": ("smooth-turn expert", "-"),
}


def _headline_section(out: Path, reproduce: str) -> str:
    """The headline stage's unshielded tables (to the goal, then past it) and whether the
    thesis's ordering BC+SAC > SAC > BC by success rate holds; empty before its evaluation."""
    parts = []
    for folder, title in (
        ("eval", "Headline: BC, SAC and BC+SAC with no shield"),
        ("eval_past_goal", "Headline: coverage in the time limit, episodes going on past 80 %"),
    ):
        results = _results(out / "headline" / folder / "results.json")
        if results is None:
            continue
        rows = [
            (name, scene, results["results"][label][scene], thesis)
            for label, (name, thesis) in _HEADLINE.items()
            if label in results["results"]
            for scene in results["scenes"]
        ]
        parts.append(_table(title, f"{reproduce} --stages=headline", "policy", "rl", rows))
        if folder == "eval":
            parts.append(_headline_ordering(results["overall"]))
    return "".join(parts)


def _headline_ordering(overall: Mapping[str, Mapping[str, Any]]) -> str:
    """Our ordering of bc_sac, sac and bc by success rate over every test start, against the
    thesis's BC+SAC > SAC > BC."""
    learned = ("bc_sac", "sac", "bc")
    if not all(label in overall for label in learned):
        return ""
    rate = {label: overall[label]["success_rate"] for label in learned}
    ours = sorted(learned, key=lambda label: -rate[label])
    strict = rate["bc_sac"] > rate["sac"] > rate["bc"]
    shown = " > ".join(f"{_HEADLINE[label][0]} ({rate[label]:.1f} %)" for label in ours)
    verdict = "reproduced" if strict else "not reproduced"
    return (
        f"Success over every test start: {shown}. The thesis's ordering BC+SAC > SAC > BC is "
        f"{verdict}.\n\n"
    )


def _validation_note(sweeps: Path) -> str:
    """Which thresholds the validation sweeps chose for BC+SAC, and where their tables are."""
    rounds = [sweeps / name for name in ("held_room", "turn_steps")]
    try:
        chosen = read_best(rounds[-1])
    except FileNotFoundError:  # the stage has not got that far
        return ""
    tables = ", ".join(f"`{p.relative_to(sweeps.parents[1]) / SWEEP_MD}`" for p in rounds)
    return (
        f"The validation-chosen shield is `{chosen.label}`, the thresholds BC+SAC scored best "
        f"with on the validation floors ({SELECTION_RULE}; sweeps: {tables}).\n\n"
    )


def write_report(
    out: Path,
    observation_sets: Sequence[str],
    ablation_trajectories: int,
    trajectory_counts: Sequence[int],
    rl_bc_run: Path,
    preset: str = "full",
    starts_per_scene: int | None = None,
) -> Path:
    """``OUTPUT/report/report.md`` plus a coverage bar chart per table; returns the markdown.

    ``preset`` goes into the commands shown; ``starts_per_scene`` (None: all 60) into the
    header."""
    report = out / "report"
    report.mkdir(parents=True, exist_ok=True)
    starts = "all 60" if starts_per_scene is None else str(starts_per_scene)
    parts = [
        "# Reproduction of the thesis's experiments\n\n",
        f"Preset `{preset}`; evaluation starts per test scene: {starts}.\n",
        f"Thesis figures: {THESIS['source']}.\n",
        "Our scenes pair by position (test_A with A, ...): compare orderings and magnitudes.\n\n",
    ]
    reproduce = f"python scripts/reproduce.py --preset={preset}"
    tables = (
        (
            "ablation",
            f"Ablation: BC per observation set, {ablation_trajectories} trajectories",
            "set",
            {
                o: out / "bc" / f"{o}_n{ablation_trajectories:02d}/eval/results.json"
                for o in observation_sets
            },
        ),
        (
            "trajectories",
            "Trajectories: BC (O4) per number of expert trajectories",
            "trajectories",
            {str(c): out / "bc" / f"O4_n{c:02d}/eval/results.json" for c in trajectory_counts},
        ),
    )
    for stage, title, what, runs in tables:
        rows, chart = _single_policy_rows(runs)
        if rows:
            command = f"{reproduce} --stages=data,{stage}"
            parts.append(_table(title, command, what, stage, rows))
            parts.append(_ordering_note(stage, chart, by_count=stage == "trajectories"))
            _write_png(
                report / f"{stage}_coverage.png",
                coverage_bar_chart(
                    chart, sorted({r[1] for r in rows}), f"{title}: coverage (mean +/- std)"
                ),
            )
    rl_results = out / "rl" / "eval" / "results.json"
    results = _results(rl_results)
    if results is not None:
        labels = _by_path(results, rl_results)
        named = {
            "frontier": labels.get("frontier"),
            "BC": labels.get(
                str((rl_bc_run / "train/checkpoints/last/pretrained_model").resolve())
            ),
            "SAC": labels.get(
                str((out / "rl/sac/run/checkpoints/last/pretrained_model").resolve())
            ),
            "BC+SAC": labels.get(
                str((out / "rl/bc_sac/run/checkpoints/last/pretrained_model").resolve())
            ),
        }
        thesis_setting = {"SAC": "SAC, continuous", "BC+SAC": "BC + SAC, continuous"}
        rl_rows, rl_chart = [], {}
        for name, label in named.items():
            if label is None:
                continue
            per_scene = results["results"][label]
            for scene in results["scenes"]:
                rl_rows.append((name, scene, per_scene[scene], thesis_setting.get(name, "-")))
            rl_chart[name] = {
                s: (per_scene[s]["coverage_mean"], per_scene[s]["coverage_std"])
                for s in results["scenes"]
            }
        parts.append(
            _table(
                "RL: SAC vs BC+SAC at equal env steps, frontier baseline",
                f"{reproduce} --stages=data,rl",
                "policy",
                "rl",
                rl_rows,
            )
        )
        _write_png(
            report / "rl_coverage.png",
            coverage_bar_chart(
                rl_chart, results["scenes"], "SAC vs BC+SAC vs frontier: coverage (mean +/- std)"
            ),
        )
        if (out / "rl" / "learning_curves.png").exists():
            parts.append("Learning curves (SAC vs BC+SAC): `rl/learning_curves.png`.\n\n")
    rows, chart = _single_policy_rows(
        {
            "BC (window pilot, L2)": out / "shielded/eval_bc/results.json",
            "SAC": out / "shielded/eval_sac/results.json",
            "BC+SAC": out / "shielded/eval_bc_sac/results.json",
            "BC+SAC, sampled actions": out / "shielded/eval_bc_sac_sampled/results.json",
            "BC, turning shield": out / "shielded/eval_bc_turn/results.json",
            "BC+SAC, turning shield": out / "shielded/eval_bc_sac_turn/results.json",
            "BC, turning + held-turn shield": out / "shielded/eval_bc_turn_held/results.json",
            "BC+SAC, turning + held-turn shield": out
            / "shielded/eval_bc_sac_turn_held/results.json",
            "BC, turning + held-turn + turn-room shield": out
            / "shielded/eval_bc_turn_room/results.json",
            "BC+SAC, turning + held-turn + turn-room shield": out
            / "shielded/eval_bc_sac_turn_room/results.json",
            "BC, validation-chosen shield": out / "shielded/eval_bc_validated/results.json",
            "BC+SAC, validation-chosen shield": out / "shielded/eval_bc_sac_validated/results.json",
        },
        {"SAC": "SAC, continuous", "BC+SAC": "BC + SAC, continuous"},
    )
    if rows:
        title = "Shielded: the project's best recipe, through the 0.1 m footprint shield"
        parts.append(_table(title, f"{reproduce} --stages=shielded", "policy", "rl", rows))
        parts.append(_validation_note(out / "shielded/shield_sweep"))
        _write_png(
            report / "shielded_coverage.png",
            coverage_bar_chart(
                chart, sorted({r[1] for r in rows}), "Through the shield: coverage (mean +/- std)"
            ),
        )
    parts.append(_headline_section(out, reproduce))
    times = out / "stage_times.json"
    if times.exists():
        parts.append("## Stage wall times (s)\n\n| stage | wall s |\n|---|---|\n")
        for stage, seconds in json.loads(times.read_text()).items():
            parts.append(f"| {stage} | {seconds:.0f} |\n")
    path = report / "report.md"
    path.write_text("".join(parts))
    return path
