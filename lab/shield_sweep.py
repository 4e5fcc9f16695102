"""Choose the footprint shield's thresholds on validation floors (``lab/sweep_shield.py``).

The shield's options (``--shield.margin``, ``--shield.turn_steps``, ``--shield.held_turn``,
``--shield.turn_room``) change what a policy achieves through it, so picking them on the floors
that are then reported makes those numbers optimistic. A sweep runs the real ``uav-eval`` once
per combination of a grid on floors that are neither training nor test floors (by default
24 procedural floors, ``gen:301``..``gen:324``), tabulates each setting, compares each one
with the best start for start, and picks the best by a rule fixed before the runs: the highest
success rate, then the lowest collision rate, then the highest mean coverage-time AUC. The
chosen setting's ``uav-eval`` flags are written to ``best.json`` for the test-floor evaluation.
Each setting's run goes to ``OUTPUT/<label>/`` and is reused when it exists with the same
policy, floors, starts, time limit and seed, so an interrupted sweep continues.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from lab.jobs import Job
from lab.paired import (
    PairedComparison,
    RunSummary,
    compare_paired,
    load_run,
    pair_runs,
    summarize_side,
)
from uav_lerobot.cli_args import comma_list
from uav_lerobot.evaluation.journal import resume_flags
from uav_lerobot.evaluation.metrics import EpisodeRecord, format_time
from uav_lerobot.evaluation.report import recorded_path
from uav_lerobot.scenes.catalog import TEST_SCENES

#: 24 procedural floors used by no training run, test set or other choice in this project
#: (``gen:101`` is fine-tuning's periodic evaluation floor, ``gen:201``-``212`` the held-out
#: floors of the published results).
VALIDATION_SCENES: tuple[str, ...] = tuple(f"gen:{seed}" for seed in range(301, 325))
#: The value of ``--turn_rooms`` that leaves the room rule off.
ROOM_OFF = "off"
#: The sweep script's options whose comma-separated values make the grid, in
#: :func:`shield_grid`'s order.
GRID_FLAGS: tuple[str, ...] = ("margins", "turn_steps", "held_turns", "turn_rooms")
SWEEP_MD = "sweep.md"
SWEEP_CSV = "sweep.csv"
BEST_JSON = "best.json"
#: Per-start differences from the best in the tables (coverage at a time depends on the limit).
PAIRED_METRICS: tuple[str, ...] = ("coverage", "auc")
SELECTION_RULE = "highest success rate, then lowest collision rate, then highest mean AUC"


def exact_text(x: float) -> str:
    """``x`` as short as ``:g`` writes it (``0.15``, ``0``), or in full where that would round
    it (``0.1234567``): the text parses back to ``x`` itself, so a run's recorded value matches."""
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


@dataclass(frozen=True)
class ShieldSetting:
    """One combination of the shield's thresholds (``uav-eval``'s ``--shield.*`` flags)."""

    margin: float
    turn_steps: int
    held_turn: float
    turn_room: float | None  # None: the room rule off

    @property
    def room_text(self) -> str:
        """The room to turn as written in labels and tables (``off`` when the rule is off)."""
        return ROOM_OFF if self.turn_room is None else exact_text(self.turn_room)

    @property
    def label(self) -> str:
        """Folder name of this setting's run, e.g. ``m0.1_turn12_held0.15_room0``."""
        margin, held = exact_text(self.margin), exact_text(self.held_turn)
        return f"m{margin}_turn{self.turn_steps}_held{held}_room{self.room_text}"

    def eval_flags(self) -> list[str]:
        """The ``uav-eval`` flags that fly a policy through this shield."""
        flags = [
            f"--shield.margin={exact_text(self.margin)}",
            f"--shield.turn_steps={self.turn_steps}",
            f"--shield.held_turn={exact_text(self.held_turn)}",
        ]
        if self.turn_room is not None:
            flags.append(f"--shield.turn_room={exact_text(self.turn_room)}")
        return flags

    def matches(self, config: dict[str, Any]) -> bool:
        """Whether a ``results.json`` configuration flew this shield: its ``shield`` section,
        or the flat ``shield_*`` flags of results written before that section existed."""
        shield = config.get("shield")
        if not isinstance(shield, dict):
            if not shield:
                return False
            shield = {k: config[f"shield_{k}"] for k in ("margin", "turn_steps", "held_turn")}
            shield["turn_room"] = config["shield_turn_room"]
        return (
            shield["margin"] is not None
            and math.isclose(shield["margin"], self.margin)
            and shield["turn_steps"] == self.turn_steps
            and math.isclose(shield["held_turn"], self.held_turn)
            and (
                shield["turn_room"] is None
                if self.turn_room is None
                else shield["turn_room"] is not None
                and math.isclose(shield["turn_room"], self.turn_room)
            )
        )


def _numbers(flag: str, value: str, kind: type, allow_off: bool = False) -> list[Any]:
    items = comma_list(value)
    if not items:
        raise ValueError(f"{flag} is empty")
    out = []
    for item in items:
        if allow_off and item == ROOM_OFF:
            out.append(None)
            continue
        try:
            number = kind(item)
        except ValueError:
            off = f" or {ROOM_OFF!r}" if allow_off else ""
            raise ValueError(f"{flag}: {item!r} is not a {kind.__name__}{off}") from None
        if number < 0:
            raise ValueError(f"{flag}: {item} is negative")
        out.append(number)
    return list(dict.fromkeys(out))


def shield_grid(
    margins: str, turn_steps: str, held_turns: str, turn_rooms: str
) -> list[ShieldSetting]:
    """Every combination of the comma-separated values (``turn_rooms`` may hold ``off``), in
    the order given; raises ``ValueError`` on an empty, non-numeric or negative value."""
    return [
        ShieldSetting(m, t, h, r)
        for m, t, h, r in itertools.product(
            _numbers("--margins", margins, float),
            _numbers("--turn_steps", turn_steps, int),
            _numbers("--held_turns", held_turns, float),
            _numbers("--turn_rooms", turn_rooms, float, allow_off=True),
        )
    ]


@dataclass(frozen=True)
class SweepRun:
    """What every setting's ``uav-eval`` run shares."""

    policy_flags: tuple[str, ...]  # --policy.path=... or --policy=...
    scenes: tuple[str, ...]
    starts: int
    time_limit_s: float
    seed: int
    workers: int

    def command(self, setting: ShieldSetting, out: Path) -> list[str]:
        """The ``uav-eval`` command of one setting into ``out``, going on from the episodes
        of a run that was cut off there."""
        return [
            str(Path(sys.executable).parent / "uav-eval"),
            *self.policy_flags,
            *setting.eval_flags(),
            f"--scene={','.join(self.scenes)}",
            f"--starts={self.starts}",
            f"--time_limit_s={exact_text(self.time_limit_s)}",
            f"--seed={self.seed}",
            f"--workers={self.workers}",
            "--progress=false",
            *resume_flags(out),
            f"--output_dir={out}",
        ]

    def reusable(self, setting: ShieldSetting, out: Path) -> bool:
        """Whether ``out`` holds a complete run of this setting; raises ``ValueError`` when it
        holds a run of anything else (another policy, floors, starts, limit or seed)."""
        results = out / "results.json"
        if not results.is_file():
            return False
        data = json.loads(results.read_text())
        config = data["config"]
        expected = {
            "scene": ",".join(self.scenes),
            "starts": self.starts,
            "time_limit_s": self.time_limit_s,
            "seed": self.seed,
        }
        config = {"scene": config.get("scenes"), **config}  # results.json before --scene
        differing = [k for k, v in expected.items() if config.get(k) != v]
        policy = config["policy"]
        given = (
            [f"--policy.path={recorded_path(results, policy['path'])}"] if policy["path"] else []
        )
        given += [f"--policy.name={policy['name']}"] if policy["name"] else []
        if sorted(given) != sorted(_canonical(self.policy_flags)):
            differing.append("policy")
        if not setting.matches(config):
            differing.append("shield")
        if differing:
            raise ValueError(
                f"{out} holds another run (its {', '.join(differing)} differ): remove it or "
                "choose another --output_dir"
            )
        return bool(data.get("complete"))


def _canonical(policy_flags: Sequence[str]) -> list[str]:
    """The policy flags as a run's configuration records them, checkpoint paths resolved."""
    out = []
    for flag in policy_flags:
        if flag.startswith("--policy.path="):
            flag = f"--policy.path={Path(flag.split('=', 1)[1]).resolve()}"
        out.append(flag.replace("--policy=", "--policy.name=", 1))
    return out


def setting_job(run: SweepRun, setting: ShieldSetting, out: Path) -> Job | None:
    """The ``uav-eval`` job of ``setting`` into ``out`` (its log ``out/../<label>.log``, one CPU
    per ``uav-eval`` worker), or None when a complete run is there."""
    if run.reusable(setting, out):
        return None
    return Job.of(run.command(setting, out), out.parent / f"{setting.label}.log", cpus=run.workers)


@dataclass(frozen=True)
class SettingResult:
    """One setting's episodes, their summary and the paired comparison with the best."""

    setting: ShieldSetting
    summary: RunSummary
    shield_change_share: float | None  # steps the shield changed / all steps, %
    versus_best: PairedComparison | None  # None for the best itself


def _change_share(records: Sequence[EpisodeRecord]) -> float | None:
    changed = [r.shield_interventions for r in records]
    if any(c is None for c in changed):
        return None
    return 100.0 * sum(c for c in changed if c is not None) / max(1, sum(r.steps for r in records))


def selection_key(summary: RunSummary) -> tuple[float, float, float]:
    """The order of :data:`SELECTION_RULE` (larger is better)."""
    o = summary.overall
    return (o.success.rate, -o.collision.rate, o.auc.mean)


def collect(settings: Sequence[ShieldSetting], output_dir: Path) -> list[SettingResult]:
    """Every setting's results, the best first, each compared start for start with the best
    (successes gained and lost, differences of coverage and AUC)."""
    runs = {s: load_run(output_dir / s.label) for s in settings}
    summaries = {s: summarize_side(s.label, [runs[s]]) for s in settings}
    ranked = sorted(settings, key=lambda s: selection_key(summaries[s]), reverse=True)
    best = ranked[0]
    return [
        SettingResult(
            setting=s,
            summary=summaries[s],
            shield_change_share=_change_share(runs[s]),
            versus_best=None
            if s == best
            else compare_paired(pair_runs([runs[best]], [runs[s]]), PAIRED_METRICS),
        )
        for s in ranked
    ]


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 2)


def _row(r: SettingResult) -> dict[str, Any]:
    o = r.summary.overall
    v = r.versus_best
    row: dict[str, Any] = {
        "label": r.setting.label,
        "margin": r.setting.margin,
        "turn_steps": r.setting.turn_steps,
        "held_turn": r.setting.held_turn,
        "turn_room": r.setting.room_text,
        "n_episodes": o.n_episodes,
        "success_rate": round(o.success.rate, 2),
        "success_ci_low": round(o.success.ci95[0], 2),
        "success_ci_high": round(o.success.ci95[1], 2),
        "collision_rate": round(o.collision.rate, 2),
        "coverage_mean": round(o.coverage.mean, 2),
        "auc": round(o.auc.mean, 2),
        "median_success_time_s": r.summary.median_success_time_s,
        "shield_change_pct": _rounded(r.shield_change_share),
    }
    for metric in ("gained", "lost"):
        row[f"{metric}_vs_best"] = None if v is None else sum(getattr(v, metric).values())
    row["auc_diff_vs_best"] = None if v is None else round(v.differences["auc"].mean, 2)
    return row


def write_csv(results: Sequence[SettingResult], path: Path) -> None:
    """One row per setting, the best first."""
    rows = [_row(r) for r in results]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def markdown_table(results: Sequence[SettingResult], run: SweepRun) -> str:
    """The sweep as a markdown page: the table (best first) and how the best was chosen."""
    n = results[0].summary.overall.n_episodes
    lines = [
        f"# Shield sweep: {len(results)} settings x {n} episodes",
        "",
        f"Floors: {', '.join(run.scenes)}; {run.starts} starts per floor; time limit "
        f"{format_time(run.time_limit_s)} s; seed {run.seed}. Chosen by: {SELECTION_RULE}.",
        "Gained / lost and the AUC difference are this setting minus the best, start for start "
        "(95 % interval).",
        "",
        "| setting | margin m | turn steps | held turn | room m | success % (95 % CI) "
        "| collisions % | coverage % | AUC | median success s | shield changes % "
        "| vs best: gained / lost | vs best: AUC |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(results):
        o, s, v = r.summary.overall, r.setting, r.versus_best
        lo, hi = o.success.ci95
        median = r.summary.median_success_time_s
        name = f"**{s.label}** (chosen)" if i == 0 else s.label
        versus = "-" if v is None else f"+{sum(v.gained.values())} / -{sum(v.lost.values())}"
        auc = "-"
        if v is not None:
            d = v.differences["auc"]
            auc = f"{d.mean:+.1f} [{d.ci95[0]:+.1f}, {d.ci95[1]:+.1f}]"
        share = "-" if r.shield_change_share is None else f"{r.shield_change_share:.1f}"
        lines.append(
            f"| {name} | {exact_text(s.margin)} | {s.turn_steps} | {exact_text(s.held_turn)} "
            f"| {s.room_text} "
            f"| {o.success.rate:.1f} [{lo:.1f}, {hi:.1f}] | {o.collision.rate:.1f} "
            f"| {o.coverage.mean:.1f} | {o.auc.mean:.1f} "
            f"| {'-' if median is None else f'{median:.0f}'} | {share} | {versus} | {auc} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(results: Sequence[SettingResult], run: SweepRun, output_dir: Path) -> Path:
    """``sweep.md``, ``sweep.csv`` and ``best.json`` (the chosen setting and its flags) into
    ``output_dir``; the path of ``best.json``."""
    (output_dir / SWEEP_MD).write_text(markdown_table(results, run))
    write_csv(results, output_dir / SWEEP_CSV)
    best = results[0]
    o = best.summary.overall
    best_path = output_dir / BEST_JSON
    best_path.write_text(
        json.dumps(
            {
                "label": best.setting.label,
                "setting": asdict(best.setting),
                "uav_eval_flags": best.setting.eval_flags(),
                "rule": SELECTION_RULE,
                "success_rate": o.success.rate,
                "collision_rate": o.collision.rate,
                "auc": o.auc.mean,
                "n_episodes": o.n_episodes,
                "scenes": list(run.scenes),
                "starts": run.starts,
            },
            indent=2,
        )
        + "\n"
    )
    return best_path


def read_best(output_dir: Path) -> ShieldSetting:
    """The setting a finished sweep chose (its ``best.json``); raises ``FileNotFoundError``
    when ``output_dir`` holds no finished sweep."""
    path = output_dir / BEST_JSON
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: the sweep has not finished")
    return ShieldSetting(**json.loads(path.read_text())["setting"])


def check_scenes(scenes: Sequence[str], allow_test_scenes: bool) -> None:
    """Refuse to choose on the test floors unless asked to (their numbers would be optimistic)."""
    if not scenes:
        raise ValueError("--scenes is empty")
    on_test = [s for s in scenes if s in TEST_SCENES]
    if on_test and not allow_test_scenes:
        raise ValueError(
            f"{', '.join(on_test)} are test floors: choosing the shield on them makes their "
            "numbers optimistic; sweep on validation floors (the default) or pass "
            "--allow_test_scenes=true"
        )
