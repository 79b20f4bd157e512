"""Durable file writes shared by the records: whole lines appended, whole files replaced.

A line is appended with one ``write`` on a descriptor opened for appending and synced before the
call returns, so a process killed at any moment leaves whole lines (at worst one torn last line,
which readers skip). A file is replaced through a temporary file and an atomic rename.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["append_line", "write_atomic"]


def append_line(path: str | Path, line: str) -> None:
    """Append ``line`` (a newline is added) to ``path`` durably."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (line.rstrip("\n") + "\n").encode("utf-8")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: str | Path, text: str) -> None:
    """Replace ``path`` with ``text`` so that readers see the old or the new file, never a part."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
