"""The run's call log: every :class:`CallRecord` as one JSON line in ``<run dir>/calls.jsonl``.

Each record is written with one ``write`` on a file opened for appending, so lines from
concurrent writers do not interleave and a killed run loses at most the line in flight;
:func:`read_call_log` skips a truncated last line. The replay backend reads this file.
An episode's log is written into the episode's staging folder with the rest of the episode, so a
finished episode folder holds its whole log (:func:`apvlm.records.episode.write_episode`). A line
is not synced to the disk (an ``fsync`` per call was 1 to 10 ms): the log is as durable as the
``episode.json`` beside it, which a system crash before the disk caught up would lose as well,
and an unfinished episode's folder is never read (the episode runs again).
"""

from __future__ import annotations

import threading
from pathlib import Path

from pydantic import ValidationError

from apvlm.core.files import append_line
from apvlm.core.folders import is_staging
from apvlm.vlm.call_record import CallRecord
from apvlm.vlm.errors import VlmConfigError

__all__ = ["CallLog", "read_call_log", "CALL_LOG_NAME"]

CALL_LOG_NAME = "calls.jsonl"


class CallLog:
    """Appends call records to a JSON-lines file.

    Args:
        path: The ``.jsonl`` file, or a run folder (then ``<folder>/calls.jsonl``).
    """

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        self.path = path if path.suffix == ".jsonl" else path / CALL_LOG_NAME
        self._lock = threading.Lock()

    def append(self, record: CallRecord) -> None:
        """Append one record as one line (not synced: see the module's docs)."""
        with self._lock:
            append_line(self.path, record.model_dump_json(), sync=False)

    def read(self) -> list[CallRecord]:
        """Return the records written so far (see :func:`read_call_log`)."""
        return read_call_log(self.path)


def read_call_log(path: str | Path) -> list[CallRecord]:
    """Read a call log.

    Args:
        path: The ``.jsonl`` file, or a run folder holding ``calls.jsonl``.

    Returns:
        The records in order; a truncated last line (a killed run) is skipped.

    Raises:
        VlmConfigError: If the file is missing, a line other than the last is malformed, or the
            folder is one being written (or left by a killed writer; see :mod:`apvlm.core.folders`).
    """
    path = Path(path)
    file = path if path.suffix == ".jsonl" else path / CALL_LOG_NAME
    if is_staging(file.parent):
        raise VlmConfigError(
            f"{file.parent} is an episode folder still being written or left unfinished, not an episode"
        )
    try:
        lines = file.read_text(encoding="utf-8").splitlines()
    except OSError:
        raise VlmConfigError(f"no call log at {file}") from None
    records = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            records.append(CallRecord.model_validate_json(line))
        except (ValidationError, ValueError):
            if number == len(lines):
                break
            raise VlmConfigError(f"{file}: line {number} is not a call record") from None
    return records
