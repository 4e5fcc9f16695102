"""A per-episode journal of an evaluation, so that a cut-off run goes on where it stopped.

``uav-eval`` appends every finished episode (its record and swept / observed cells, without
frames) to ``episodes.journal`` in the output folder as it comes. The file starts with a key
of the run's settings and jobs; ``--resume=true`` reads the episodes back when the key
matches and runs only the rest. A frame cut short by a kill is dropped. The file is a stream
of pickles: a local cache written and read by this package, not an exchange format.
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from uav_lerobot.evaluation.runner import EpisodeJob, EpisodeOutput, RunSettings

JOURNAL = "episodes.journal"
_FORMAT = 1


class JournalError(ValueError):
    """A journal that cannot be resumed from: not one, or written by another evaluation."""


def resume_flags(output_dir: Path) -> list[str]:
    """``uav-eval``'s ``--resume=true`` when ``output_dir`` holds a journal of a cut-off run."""
    return ["--resume=true"] if (output_dir / JOURNAL).exists() else []


def journal_key(settings: RunSettings, jobs: Sequence[EpisodeJob]) -> str:
    """A digest of everything that decides the episodes' outcomes (frozen dataclass reprs)."""
    return hashlib.sha256(repr((settings, tuple(jobs))).encode()).hexdigest()


class EpisodeJournal:
    """The finished episodes of one evaluation, on disk at ``path``.

    ``resume=False`` starts a new journal (replacing any file there); ``resume=True`` reads
    the episodes of an earlier run with the same ``key`` (a missing file reads as none) and
    raises ``JournalError`` if the file is no journal or its key differs.
    """

    def __init__(self, path: Path, key: str, resume: bool) -> None:
        self.path = path
        self.done: list[EpisodeOutput] = []
        self.elapsed_s = 0.0  # wall time of the earlier runs, to their last finished episode
        if resume and path.exists():
            self._read(key)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("wb") as f:
                pickle.dump({"format": _FORMAT, "key": key}, f)

    def _read(self, key: str) -> None:
        with self.path.open("r+b") as f:
            try:
                header = pickle.load(f)
            except (EOFError, pickle.UnpicklingError) as e:
                raise JournalError(f"{self.path} is not an evaluation journal ({e})") from e
            if not isinstance(header, dict) or header.get("format") != _FORMAT:
                raise JournalError(f"{self.path} is not an evaluation journal of this version")
            if header.get("key") != key:
                raise JournalError(
                    f"{self.path} was written by an evaluation with other policies, scenes, "
                    "starts or settings: give the same flags to go on from it, or drop "
                    "--resume to start over"
                )
            good = f.tell()
            while True:
                try:
                    elapsed_s, output = pickle.load(f)
                except (EOFError, pickle.UnpicklingError, ValueError, TypeError):
                    break  # the end, or a frame cut short by a kill
                self.done.append(output)
                self.elapsed_s = elapsed_s
                good = f.tell()
            f.truncate(good)

    def append(self, output: EpisodeOutput, elapsed_s: float) -> None:
        """Add a finished episode (its frames left out) and the run's wall time so far."""
        entry = (elapsed_s, replace(output, recording=None))
        with self.path.open("ab") as f:
            pickle.dump(entry, f)
