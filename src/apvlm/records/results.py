"""``results.jsonl``: one :class:`ResultsLine` per finished episode, appended atomically, read back in one place.

Only the sweep's parent process writes. Each line is written with a single ``write`` on a file
opened for appending and is flushed and synced before the next job is counted as done, so a
killed sweep leaves whole lines only, except possibly a torn last line, which :meth:`ResultsFile.read`
skips (and :meth:`ResultsFile.repair` removes) so that its episode simply runs again.

Unreadable lines: a torn line (not JSON), a line that is not UTF-8, and a JSON line that is not a
results line (``42``, ``null``, a list, a field of the wrong type) are all skipped the same way,
each with a one-line reason the caller can warn with; :meth:`ResultsFile.repair` moves them to
``results.jsonl.dropped`` beside the file (nothing is lost) and their episodes run again. A line
of another schema version is not skipped: it is refused (:class:`RecordVersionError`), since it
means the whole file was written by another apvlm.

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
from apvlm.core.text import not_utf8
from apvlm.records.episode import EpisodeRecord, EpisodeSummary
from apvlm.records.errors import RecordError, RecordVersionError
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

    @property
    def agent_text(self) -> str:
        """The job's agent settings that differ from the defaults, e.g. ``budget=verdicts`` ('' for none)."""
        settings = self.job.get("agent") or {}
        return ", ".join(f"{k}={v}" for k, v in sorted(settings.items()))

    def to_line(self) -> str:
        """The line as written: compact JSON with sorted keys."""
        return json.dumps(self.model_dump(mode="json"), separators=(",", ":"), sort_keys=True)


@dataclass(frozen=True)
class ResultsRead:
    """What :meth:`ResultsFile.read` found.

    Attributes:
        lines: The results lines, the first one per key, in file order.
        skipped: One reason per unreadable line skipped (see the module docs), e.g.
            ``line 3: not UTF-8 text (byte 12 is 0xff)``.
    """

    lines: list[ResultsLine]
    skipped: tuple[str, ...] = ()


class ResultsFile:
    """The results of one sweep folder.

    Args:
        path: ``<out>/results.jsonl``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @property
    def dropped_path(self) -> Path:
        """Where :meth:`repair` keeps the unreadable lines it removes: ``results.jsonl.dropped``."""
        return self.path.with_name(self.path.name + ".dropped")

    def read(self) -> ResultsRead:
        """The complete lines, in file order, the first one per key (see the module docs), and a
        reason for each unreadable line skipped.

        Raises:
            RecordVersionError: A line was written in another schema version.
        """
        lines: list[ResultsLine] = []
        seen: set[str] = set()
        skipped = []
        for _, line, problem in self._parse():
            if problem is not None:
                skipped.append(problem)
            elif line is not None and line.key not in seen:  # the first line of a key wins (module docs)
                seen.add(line.key)
                lines.append(line)
        return ResultsRead(lines, tuple(skipped))

    def _parse(self) -> list[tuple[bytes, ResultsLine | None, str | None]]:
        """Each line of the file: its bytes, and the results line or why it is unreadable
        (both None for a blank line)."""
        if not self.path.exists():
            return []
        out: list[tuple[bytes, ResultsLine | None, str | None]] = []
        for number, raw in enumerate(self.path.read_bytes().splitlines(), start=1):
            where = f"line {number}"
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as error:
                out.append((raw, None, f"{where}: {not_utf8(error)}"))
                continue
            if not text.strip():
                out.append((raw, None, None))
                continue
            try:
                data = json.loads(text)
            except json.JSONDecodeError:
                out.append((raw, None, f"{where}: not JSON (torn by a kill mid-write?)"))
                continue
            try:
                line = validate_record(ResultsLine, data, source=f"{self.path}: {where}")
            except RecordVersionError:
                raise
            except RecordError as error:
                out.append((raw, None, str(error).removeprefix(f"{self.path}: ")))
                continue
            out.append((raw, line, None))
        return out

    def load(self) -> list[ResultsLine]:
        """The complete lines, the first one per key (see :meth:`read`)."""
        return self.read().lines

    def repair(self) -> tuple[str, ...]:
        """Rewrite the file without its unreadable lines, which are appended to
        :attr:`dropped_path`; returns a reason per line dropped (see :meth:`read`).

        Raises:
            RecordVersionError: A line was written in another schema version (nothing is rewritten).
        """
        parsed = self._parse()
        dropped = [(raw, problem) for raw, _, problem in parsed if problem is not None]
        if dropped:
            with self.dropped_path.open("ab") as kept:
                kept.write(b"".join(raw + b"\n" for raw, _ in dropped))
        good = [raw for raw, line, _ in parsed if line is not None]
        if dropped or (parsed and not self.path.read_bytes().endswith(b"\n")):
            write_atomic(self.path, "".join(raw.decode("utf-8") + "\n" for raw in good))
        return tuple(problem for _, problem in dropped)

    def done_keys(self) -> set[str]:
        """Keys of the episodes already recorded."""
        return {line.key for line in self.load()}

    def append(self, line: ResultsLine) -> None:
        """Append one line, durably."""
        append_line(self.path, line.to_line())
