"""Reading back the .rrd files the viz tests write (``rerun.experimental.RrdReader``)."""

from __future__ import annotations

import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
from rerun.experimental import RrdReader

from uav_lerobot.viz.viewer import rerun_executable


def entity_rows(path: Path, timeline: str = "step") -> dict[str, int]:
    """Rows on ``timeline`` per entity of the recording in ``path`` (static chunks excluded)."""
    rows: dict[str, int] = defaultdict(int)
    for chunk in RrdReader(path).store().stream().to_chunks():
        if not chunk.is_static and timeline in chunk.timeline_names:
            rows[chunk.entity_path] += chunk.num_rows
    return dict(rows)


def column(path: Path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """``(step values, component values per row)`` of ``entity``'s temporal rows, by step."""
    steps: list[int] = []
    values: list = []
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        steps += batch.column("step").to_pylist()
        values += batch.column(component).to_pylist()
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps)[order], [values[i] for i in order]


def static_value(path: Path, entity: str, component: str) -> list:
    """The static value of ``entity``'s ``component``."""
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
    raise KeyError(f"{entity} has no static {component}")


def verify_rrd(path: Path) -> None:
    """``rerun rrd verify`` must accept the file."""
    out = subprocess.run(
        [rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr


def frames(path: Path, entity: str, component: str, dtype: type, shape: tuple[int, ...]):
    """``(steps, (n, *shape) array)`` of an image entity's buffer column, by step."""
    steps, blobs = [], []
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        steps += batch.column("step").to_pylist()
        raw = np.asarray(batch.column(component).flatten().flatten(), dtype=np.uint8)
        blobs.append(raw.view(dtype).reshape(batch.num_rows, *shape))
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps)[order], np.concatenate(blobs)[order]


def scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, values)`` of a Scalars entity."""
    steps, values = column(path, entity, "Scalars:scalars")
    return steps, np.array([v[0] for v in values])
