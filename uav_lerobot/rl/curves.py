"""Learning curves of a fine-tuning run: rows of ``curves.csv``, drawn to ``curves.png``."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from uav_lerobot.evaluation.plots import line_chart, panel_grid

#: Columns of ``curves.csv``, in order.
COLUMNS: tuple[str, ...] = (
    "env_steps",
    "updates",
    "wall_s",
    "episodes",
    "return",
    "coverage",
    "success_rate",
    "collision_rate",
    "alpha",
    "entropy",
    "critic_loss",
    "actor_loss",
    "q_mean",
    "env_steps_per_s",
    "updates_per_s",
    "bc_loss",  # only with --offline.bc_weight
    "shield_rate",  # only with --shield.margin: share of env steps the shield changed
)
#: Panels of ``curves.png``: (column, title, y label).
PANELS: tuple[tuple[str, str, str], ...] = (
    ("return", "Episode return", "return"),
    ("coverage", "Coverage at episode end", "coverage"),
    ("success_rate", "Success rate (coverage >= 80 %)", "rate"),
    ("collision_rate", "Collision rate", "rate"),
    ("alpha", "Entropy coefficient", "alpha"),
    ("critic_loss", "Critic loss", "loss"),
    ("actor_loss", "Actor loss", "loss"),
    ("entropy", "Policy entropy (-log pi)", "nats"),
    ("q_mean", "Mean Q(s, a)", "Q"),
)


#: Columns of ``evaluations.csv``.
EVAL_COLUMNS: tuple[str, ...] = (
    "env_steps",
    "episodes",
    "coverage",
    "success_rate",
    "collision_rate",
    "time_s",
    "return",
)


def append_row(path: Path, row: Mapping[str, Any], columns: Sequence[str] = COLUMNS) -> None:
    """Append one row (missing columns empty) to the CSV at ``path``, writing the header first;
    a CSV that exists keeps its own header (a run resumed by a version with other columns)."""
    new = not path.exists()
    if not new:
        with path.open(newline="") as f:
            columns = next(csv.reader(f), None) or list(columns)
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in columns})


def drop_rows_after(path: Path, env_steps: int) -> int:
    """Remove the rows of the CSV at ``path`` logged after ``env_steps`` (those of a run cut
    off past the checkpoint it resumes from, which the resumed run logs again); how many."""
    if not path.exists():
        return 0
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        columns, rows = reader.fieldnames or [], list(reader)
    kept = [r for r in rows if int(float(r["env_steps"])) <= env_steps]
    if len(kept) < len(rows):
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(kept)
    return len(rows) - len(kept)


def read_rows(path: Path) -> list[dict[str, float]]:
    """The CSV's rows as floats (empty cells: NaN)."""
    with path.open(newline="") as f:
        return [
            {k: float(v) if v != "" else float("nan") for k, v in r.items()}
            for r in csv.DictReader(f)
        ]


def curves_figure(runs: Mapping[str, Sequence[Mapping[str, float]]]) -> np.ndarray:
    """One panel per :data:`PANELS` entry, one line per run (``runs[name] = rows``), against env
    steps; an RGB uint8 image."""
    panels = []
    for column, title, ylabel in PANELS:
        series = {
            name: ([r["env_steps"] for r in rows], [r.get(column, float("nan")) for r in rows])
            for name, rows in runs.items()
        }
        panels.append(line_chart(series, title, "env steps", ylabel))
    return panel_grid(panels, columns=3)


def write_figure(csv_path: Path, png_path: Path, name: str = "run") -> None:
    """Draw ``csv_path``'s rows to ``png_path``."""
    image = curves_figure({name: read_rows(csv_path)})
    cv2.imwrite(str(png_path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
