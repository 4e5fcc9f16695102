"""Per-episode provenance: where each recorded episode came from.

Two copies are kept, so that LeRobot's own tools cannot lose it:

- the episode's task string ends with ``" #provenance " + JSON`` of the core fields (scene,
  spawn, expert, mode, seed, controller, augmentation). Tasks travel with every frame, so
  ``merge_datasets``, ``split_dataset``, ``delete_episodes`` and the Hub keep them;
- ``meta/uav_provenance.json`` (a sidecar LeRobot ignores but pushes and pulls) maps each episode
  index to the core fields plus the outcome (steps, final coverage, end reason, times, versions).

:func:`episode_provenance` reads the sidecar and falls back to the task strings for episodes it
does not cover (after a merge, or an episode committed just before a crash).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

PROVENANCE_FILE = "meta/uav_provenance.json"
TASK_MARKER = " #provenance "
#: The fields encoded in the task string.
CORE_FIELDS = ("scene", "spawn", "expert", "mode", "seed", "controller", "augmentation")


def provenance_task(task: str, provenance: Mapping[str, Any]) -> str:
    """``task`` with the core provenance fields appended (compact, key-sorted JSON)."""
    if TASK_MARKER in task:
        raise ValueError(f"the task text must not contain {TASK_MARKER.strip()!r}")
    core = {k: provenance[k] for k in CORE_FIELDS if k in provenance}
    return task + TASK_MARKER + json.dumps(core, sort_keys=True, separators=(",", ":"))


def parse_task(task: str) -> tuple[str, dict[str, Any]]:
    """Split a task string into its text and its provenance (``{}`` when it carries none)."""
    text, marker, payload = task.partition(TASK_MARKER)
    if not marker:
        return task, {}
    try:
        return text, json.loads(payload)
    except json.JSONDecodeError:
        return task, {}


def read_sidecar(root: Path) -> dict[int, dict[str, Any]]:
    """The sidecar's records by episode index (``{}`` when there is no sidecar)."""
    path = Path(root) / PROVENANCE_FILE
    if not path.is_file():
        return {}
    return {int(k): v for k, v in json.loads(path.read_text()).items()}


def write_sidecar(root: Path, records: Mapping[int, Mapping[str, Any]]) -> None:
    """Replace the sidecar atomically (write a temporary file, then rename it)."""
    path = Path(root) / PROVENANCE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    body = {str(k): dict(sorted(v.items())) for k, v in sorted(records.items())}
    tmp.write_text(json.dumps(body, indent=1) + "\n")
    os.replace(tmp, path)


def episode_provenance(root: str | Path) -> list[dict[str, Any]]:
    """Provenance of every episode of the dataset at ``root``, in episode order.

    Each dict has ``episode_index`` and ``task`` (the text without the provenance suffix), the
    core fields, and, where the sidecar has them, the outcome fields. Episodes with neither a
    sidecar record nor a provenance task get only ``episode_index`` and ``task``.
    """
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    root = Path(root)
    meta = LeRobotDatasetMetadata("local/provenance", root=root)
    sidecar = read_sidecar(root)
    out = []
    for ep in meta.episodes:
        index = int(ep["episode_index"])
        text, core = parse_task(ep["tasks"][0]) if ep["tasks"] else ("", {})
        record = {"episode_index": index, "task": text, **core, **sidecar.get(index, {})}
        out.append(record)
    return out
