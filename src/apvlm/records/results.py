"""``results.jsonl``: one line per finished episode, appended atomically, read back for resuming.

Only the sweep's parent process writes. Each line is written with a single ``write`` on a file
opened for appending and is flushed and synced before the next job is counted as done, so a
killed sweep leaves whole lines only, except possibly a torn last line, which :func:`load` drops
(and :meth:`ResultsFile.repair` removes) so that its episode simply runs again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from apvlm.core.files import append_line, write_atomic

__all__ = ["ResultsFile"]


class ResultsFile:
    """The results of one sweep folder.

    Args:
        path: ``<out>/results.jsonl``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def load(self) -> list[dict[str, Any]]:
        """The complete records, in file order, one per key; a torn trailing line is skipped."""
        if not self.path.exists():
            return []
        records, seen = [], set()
        for line in self.path.read_text(encoding="utf-8").splitlines():
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line torn by a kill mid-write: its episode runs again
            if record.get("key") in seen:
                continue  # recorded twice (two sweeps raced before the lock existed): keep the first
            seen.add(record.get("key"))
            records.append(record)
        return records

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
        return {r["key"] for r in self.load() if "key" in r}

    def append(self, record: dict[str, Any]) -> None:
        """Append one record as one line, durably."""
        append_line(self.path, json.dumps(record, separators=(",", ":"), sort_keys=True))
