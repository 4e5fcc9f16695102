"""Draw and pool the periodic evaluations of several ``uav-finetune`` runs.

Usage::

    python -m lab.plot_evaluations validation.png O4=runs/sac_O4 O7=runs/sac_O7/evaluations.csv \
        --pool 350000-550000

Each ``LABEL=PATH`` is one run's ``evaluations.csv`` (or its output folder). The figure has one
panel per metric (success, collisions, coverage against env steps), one line per run. The
markdown printed on stdout gives each run's rows side by side and, with ``--pool FROM-TO``, the
pooled episodes of the rows in that range of env steps: successes and collisions counted
(episodes x rate) and the episode-weighted mean coverage.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2

from uav_lerobot.evaluation.plots import line_chart, panel_grid

METRICS = (("success_rate", "success"), ("collision_rate", "collisions"), ("coverage", "coverage"))


@dataclass(frozen=True)
class EvalRow:
    """One periodic evaluation: env steps, episodes, and the three rates in [0, 1]."""

    env_steps: int
    episodes: int
    success_rate: float
    collision_rate: float
    coverage: float


@dataclass(frozen=True)
class Pooled:
    """The episodes of several evaluations taken together."""

    episodes: int
    successes: int
    collisions: int
    coverage: float


def read_evaluations(path: Path) -> list[EvalRow]:
    """The rows of ``evaluations.csv`` at ``path`` (or in the folder ``path``)."""
    if path.is_dir():
        path = path / "evaluations.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    with path.open() as f:
        return [
            EvalRow(
                int(r["env_steps"]),
                int(r["episodes"]),
                float(r["success_rate"]),
                float(r["collision_rate"]),
                float(r["coverage"]),
            )
            for r in csv.DictReader(f)
        ]


def pool(rows: Sequence[EvalRow], first: int, last: int) -> Pooled:
    """The episodes of the rows with ``first <= env_steps <= last`` taken together."""
    chosen = [r for r in rows if first <= r.env_steps <= last]
    if not chosen:
        raise ValueError(f"no evaluation between {first} and {last} env steps")
    episodes = sum(r.episodes for r in chosen)
    return Pooled(
        episodes,
        round(sum(r.episodes * r.success_rate for r in chosen)),
        round(sum(r.episodes * r.collision_rate for r in chosen)),
        sum(r.episodes * r.coverage for r in chosen) / episodes,
    )


def markdown(runs: dict[str, list[EvalRow]], pooled: dict[str, Pooled] | None) -> str:
    """The runs' rows side by side (success / collisions / coverage, %), then the pooled
    figures."""
    steps = sorted({r.env_steps for rows in runs.values() for r in rows})
    header = "| env steps | " + " | ".join(runs) + " |"
    lines = [
        "Success / collisions / coverage (%) of each periodic evaluation:",
        "",
        header,
        "|---" * (len(runs) + 1) + "|",
    ]
    for step in steps:
        cells = []
        for rows in runs.values():
            row = next((r for r in rows if r.env_steps == step), None)
            cells.append(
                "-"
                if row is None
                else f"{100 * row.success_rate:.1f} / {100 * row.collision_rate:.1f} / "
                f"{100 * row.coverage:.1f}"
            )
        lines.append(f"| {step // 1000}k | " + " | ".join(cells) + " |")
    if pooled:
        lines += [
            "",
            "| run | episodes | success | collisions | coverage |",
            "|---|---|---|---|---|",
        ]
        for label, p in pooled.items():
            lines.append(
                f"| {label} | {p.episodes} | {p.successes} ({100 * p.successes / p.episodes:.1f} %)"
                f" | {p.collisions} ({100 * p.collisions / p.episodes:.1f} %)"
                f" | {100 * p.coverage:.1f} % |"
            )
    return "\n".join(lines)


def draw(runs: dict[str, list[EvalRow]], out: Path) -> None:
    """One panel per metric, one line per run, against env steps (k)."""
    panels = [
        line_chart(
            {
                label: ([r.env_steps / 1000 for r in rows], [100 * getattr(r, f) for r in rows])
                for label, rows in runs.items()
            },
            title,
            "env steps (k)",
            "%",
        )
        for f, title in METRICS
    ]
    image = panel_grid(panels, columns=len(panels))
    if not cv2.imwrite(str(out), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise ValueError(f"cannot write {out}")


def _run(text: str) -> tuple[str, Path]:
    label, sep, path = text.partition("=")
    if not sep or not label or not path:
        raise argparse.ArgumentTypeError(f"expected LABEL=PATH, got {text!r}")
    return label, Path(path)


def _range(text: str) -> tuple[int, int]:
    first, sep, last = text.partition("-")
    try:
        lo, hi = int(first), int(last)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FROM-TO env steps, got {text!r}") from None
    if not sep or lo > hi:
        raise argparse.ArgumentTypeError(f"expected FROM-TO with FROM <= TO, got {text!r}")
    return lo, hi


def main(argv: Sequence[str] | None = None) -> int:
    """Draw the figure, print the markdown; 2 and one line on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the figure to write (.png)")
    parser.add_argument("runs", nargs="+", type=_run, help="LABEL=evaluations.csv (or its folder)")
    parser.add_argument("--pool", type=_range, help="FROM-TO env steps whose rows to pool")
    args = parser.parse_args(argv)
    try:
        runs = {label: read_evaluations(path) for label, path in args.runs}
        pooled = (
            {label: pool(rows, *args.pool) for label, rows in runs.items()} if args.pool else None
        )
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"plot_evaluations: {e}", file=sys.stderr)
        return 2
    draw(runs, args.out)
    print(markdown(runs, pooled))
    return 0


if __name__ == "__main__":
    sys.exit(main())
