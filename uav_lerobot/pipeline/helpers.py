"""Pure helpers of ``uav-demo``: child environments, command display, file-tree comparison,
log and result parsing, and the output-directory guard. Standard library only."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import shutil
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "DEMO_MARKER",
    "LEGACY_DEMO_FILES",
    "OutputDirError",
    "child_env",
    "display_command",
    "eval_headlines",
    "last_log_line",
    "parse_train_losses",
    "prepare_output_dir",
    "tree_differences",
    "tree_digest",
]

#: File that marks a directory as written by ``uav-demo`` (so a rerun may wipe it).
DEMO_MARKER = ".uav-demo"
#: What the old scripted-flight demo wrote into ``outputs/demo``: safe to replace.
LEGACY_DEMO_FILES = frozenset({"flight.png"})
#: Discard port on loopback: nothing listens, so an offline stage cannot reach any Hub.
OFFLINE_ENDPOINT = "http://127.0.0.1:9"
#: Token the loopback Hub accepts (any bearer token may write there).
LOOPBACK_TOKEN = "uav-demo-loopback-token"
#: Training-loss lines of ``lerobot-train``'s log (``step:5 smpl:80 ... loss:0.613 ...``).
_LOSS_RE = re.compile(r"step:([0-9.]+)([KMB]?) .*?\bloss:([0-9.]+)")
_SUFFIX = {"": 1, "K": 10**3, "M": 10**6, "B": 10**9}


class OutputDirError(Exception):
    """The output directory cannot be used (it holds something uav-demo did not write)."""


def child_env(base: Mapping[str, str], home: Path, hub_url: str | None = None) -> dict[str, str]:
    """Environment of a stage's child process.

    Every cache lives under ``home`` (``HF_HOME``, ``HF_LEROBOT_HOME``), telemetry, update checks,
    Xet and W&B are off, and user tokens are dropped. Without ``hub_url`` the stage is offline
    (``HF_HUB_OFFLINE=1``, endpoint on a loopback discard port); with it, the stage talks to
    that loopback Hub only, with a dummy token.
    """
    env = {k: v for k, v in base.items() if k not in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN")}
    env.update(
        HF_HOME=str(home / "hf_home"),
        HF_LEROBOT_HOME=str(home / "lerobot_home"),
        HF_HUB_DISABLE_TELEMETRY="1",
        HF_HUB_DISABLE_UPDATE_CHECK="1",
        HF_HUB_DISABLE_XET="1",
        WANDB_MODE="disabled",
        HF_HUB_OFFLINE="1",
        HF_ENDPOINT=OFFLINE_ENDPOINT,
    )
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if hub_url is not None:
        host = re.match(r"^http://(127\.\d+\.\d+\.\d+|localhost|\[::1\]):\d+/?$", hub_url)
        if host is None:
            raise ValueError(f"refusing a non-loopback Hub endpoint: {hub_url!r}")
        env.update(HF_HUB_OFFLINE="0", HF_ENDPOINT=hub_url.rstrip("/"), HF_TOKEN=LOOPBACK_TOKEN)
    return env


def _short(arg: str, cwd: Path) -> str:
    """An absolute path under ``cwd`` shown relative to it (``.venv/bin/uav-record``)."""
    if not arg.startswith("/"):
        if "=/" in arg:
            flag, _, value = arg.partition("=")
            return f"{flag}={_short(value, cwd)}"
        return arg
    try:
        rel = os.path.relpath(arg, cwd)
    except ValueError:
        return arg
    return arg if rel.startswith("..") else rel


def display_command(
    cmd: Sequence[str], cwd: Path, env_shown: Mapping[str, str] | None = None
) -> str:
    """The command as a user would type it in ``cwd``: shell-quoted, paths under ``cwd``
    relative, with the environment variables that matter in front."""
    prefix = [f"{k}={shlex.quote(v)}" for k, v in (env_shown or {}).items()]
    return " ".join(prefix + [shlex.quote(_short(a, cwd)) for a in cmd])


def last_log_line(path: Path, width: int = 100) -> str:
    """The latest non-empty line of a log (tqdm's ``\\r`` updates count as lines), cut to
    ``width`` characters; ``""`` if there is none."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 4096))
            tail = fh.read().decode("utf-8", errors="replace")
    except OSError:
        return ""
    lines = [ln.strip() for ln in re.split(r"[\r\n]+", tail) if ln.strip()]
    if not lines:
        return ""
    line = re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", lines[-1])
    return line if len(line) <= width else line[: width - 3] + "..."


def _ignored(rel: str, ignore: Iterable[str]) -> bool:
    return any(rel == p.rstrip("/") or rel.startswith(p) for p in ignore)


def tree_digest(root: Path, ignore: Iterable[str] = (".cache/",)) -> dict[str, str]:
    """``{relative posix path: sha256}`` of every file under ``root``, except paths that equal
    or start with an ``ignore`` prefix (``"images/"``)."""
    ignore = tuple(ignore)
    out: dict[str, str] = {}
    for path in sorted(Path(root).rglob("*")):
        rel = path.relative_to(root).as_posix()
        if path.is_file() and not _ignored(rel, ignore):
            digest = hashlib.sha256()
            with open(path, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    digest.update(block)
            out[rel] = digest.hexdigest()
    return out


def tree_differences(
    pushed: Mapping[str, str],
    pulled: Mapping[str, str],
    allowed_extra: Iterable[str] = (".gitattributes", "README.md"),
) -> list[str]:
    """What differs between a pushed and a pulled tree (:func:`tree_digest`): files missing
    or changed in the pulled copy, and pulled files that were never pushed (except the Hub's own
    ``allowed_extra``). Empty when the copies match."""
    allowed = set(allowed_extra)
    problems = [f"missing in the pulled copy: {p}" for p in pushed if p not in pulled]
    problems += [f"content differs: {p}" for p in pushed if p in pulled and pulled[p] != pushed[p]]
    problems += [
        f"not pushed but pulled: {p}" for p in pulled if p not in pushed and p not in allowed
    ]
    return problems


def dataset_size(root: Path) -> str:
    """``"N episodes, M frames"`` of the LeRobot dataset at ``root`` (from ``meta/info.json``)."""
    info = json.loads((root / "meta" / "info.json").read_text())
    return f"{info['total_episodes']} episodes, {info['total_frames']} frames"


def parse_train_losses(log: str) -> list[tuple[int, float]]:
    """``(step, loss)`` of every training-log line of ``lerobot-train``. LeRobot abbreviates
    steps from 1000 on (``step:1K``, ``step:2.5K``), so those steps are rounded."""
    return [
        (round(float(num) * _SUFFIX[suffix]), float(loss))
        for num, suffix, loss in _LOSS_RE.findall(log)
    ]


def eval_headlines(results: Mapping[str, Any], scene: str | None = None) -> list[dict[str, Any]]:
    """One row per policy of a ``uav-eval`` ``results.json``: coverage, time, collision and
    success for ``scene`` (default: the pooled ``overall`` summary)."""
    rows = []
    for spec in results.get("policies", []):
        name = spec["name"]
        summary = results["results"][name][scene] if scene else results["overall"][name]
        rows.append(
            {
                "policy": name,
                "episodes": summary["n_episodes"],
                "coverage_mean": summary["coverage_mean"],
                "coverage_std": summary["coverage_std"],
                "time_mean": summary["time_mean"],
                "collision_rate": summary["collision_rate"],
                "success_rate": summary["success_rate"],
            }
        )
    return rows


def prepare_output_dir(path: Path) -> None:
    """Make ``path`` an empty directory marked as the demo's.

    A missing or empty directory, one marked by an earlier ``uav-demo`` run (:data:`DEMO_MARKER`)
    or one holding only the old demo's files is (re)created empty; anything else is refused
    with :class:`OutputDirError`, so a mistyped ``--output_dir`` never wipes user data.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"{path} exists and is not a directory")
    if path.is_dir():
        names = {p.name for p in path.iterdir()}
        if names and DEMO_MARKER not in names and not names <= LEGACY_DEMO_FILES:
            raise OutputDirError(
                f"{path} is not empty and was not written by uav-demo (no {DEMO_MARKER} file): "
                "pick another --output_dir or remove it"
            )
        shutil.rmtree(path)
    path.mkdir(parents=True)
    (path / DEMO_MARKER).write_text("written by uav-demo; rerunning the demo replaces it\n")
