"""``results.jsonl``: one :class:`ResultsLine` per finished episode, appended atomically, read back in one place.

Only the sweep's parent process writes. Each line is written with a single ``write`` on a file
opened for appending and is flushed and synced before the next job is counted as done, so a
killed sweep leaves whole lines only, except possibly a torn last line, which :meth:`ResultsFile.read`
skips (and :meth:`ResultsFile.repair` removes) so that its episode simply runs again.

Duplicate keys: when two lines have the same ``key`` (two sweeps raced on one folder before the
lock existed, or files were concatenated by hand), the **first** line is kept and the later
ones are ignored. The first is the one a resumed sweep counted as done, so every reader (the
sweep, the report, the sweep page) sees the episodes the sweep itself saw.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from apvlm.core.files import append_line, write_atomic
from apvlm.records.episode import EpisodeRecord, EpisodeSummary
from apvlm.records.version import validate_record

__all__ = ["ResultsLine", "ResultsRead", "ResultsFile", "RESULTS_FILE"]

RESULTS_FILE = "results.jsonl"
"""The results file of a sweep folder: one line per finished episode."""


class ResultsLine(EpisodeSummary):
    """One line of ``results.jsonl``: the episode's summary (no steps, no trajectory) and where it lives.

    Attributes:
        key: The job's key (unique per episode of the sweep).
        method: The method the job ran (an action space or a baseline).
        job: The job's fields (:meth:`apvlm.app.jobs.Job.as_dict`).
        episode_dir: The episode folder, relative to the sweep folder.
        n_steps: The episode's iterations.
    """

    key: str
    method: str
    job: dict[str, Any]
    episode_dir: str
    n_steps: int

    @classmethod
    def from_record(
        cls, record: EpisodeRecord, *, key: str, method: str, job: dict[str, Any], episode_dir: str
    ) -> ResultsLine:
        """The results line of an episode record."""
        summary = {name: getattr(record, name) for name in EpisodeSummary.model_fields}
        return cls(**summary, key=key, method=method, job=job, episode_dir=episode_dir, n_steps=len(record.steps))

    def to_line(self) -> str:
        """The line as written: compact JSON with sorted keys."""
        return json.dumps(self.model_dump(mode="json"), separators=(",", ":"), sort_keys=True)


@dataclass(frozen=True)
class ResultsRead:
    """What :meth:`ResultsFile.read` found: the lines (first per key, file order) and the torn lines skipped."""

    lines: list[ResultsLine]
    torn: int


class ResultsFile:
    """The results of one sweep folder.

    Args:
        path: ``<out>/results.jsonl``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def read(self) -> ResultsRead:
        """The complete lines, in file order, the first one per key (see the module docs), and how
        many lines were torn (not JSON: a kill mid-write) and skipped.

        Raises:
            RecordVersionError: A line was written in another schema version.
            RecordError: A line is JSON but not a results line (its first bad field is named).
        """
        if not self.path.exists():
            return ResultsRead([], 0)
        lines: list[ResultsLine] = []
        seen: set[str] = set()
        torn = 0
        for number, text in enumerate(self.path.read_text(encoding="utf-8").splitlines(), start=1):
            if not text.strip():
                continue
            try:
                data = json.loads(text)
            except json.JSONDecodeError:
                torn += 1  # a line torn by a kill mid-write: its episode runs again
                continue
            line = validate_record(ResultsLine, data, source=f"{self.path}: line {number}")
            if line.key in seen:
                continue  # the first line of a key wins (module docs)
            seen.add(line.key)
            lines.append(line)
        return ResultsRead(lines, torn)

    def load(self) -> list[ResultsLine]:
        """The complete lines, the first one per key (see :meth:`read`)."""
        return self.read().lines

    def repair(self) -> int:
        """Rewrite the file without torn lines; returns how many were dropped."""
        if not self.path.exists():
            return 0
        lines = self.path.read_text(encoding="utf-8").splitlines()
        good = []
        for line in lines:
            try:
                json.loads(line)
                good.append(line)
            except json.JSONDecodeError:
                continue
        dropped = len([ln for ln in lines if ln.strip()]) - len(good)
        if dropped or (lines and not self.path.read_bytes().endswith(b"\n")):
            write_atomic(self.path, "".join(g + "\n" for g in good))
        return dropped

    def done_keys(self) -> set[str]:
        """Keys of the episodes already recorded."""
        return {line.key for line in self.load()}

    def append(self, line: ResultsLine) -> None:
        """Append one line, durably."""
        append_line(self.path, line.to_line())
