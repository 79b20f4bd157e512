"""Durable writes: a line appended is synced unless told not to be."""

import os

from apvlm.core.files import append_line


def test_append_line_syncs_unless_told_not_to(tmp_path, monkeypatch):
    synced: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd))[1])
    append_line(tmp_path / "r.jsonl", "a")
    assert len(synced) == 1
    append_line(tmp_path / "r.jsonl", "b", sync=False)
    assert len(synced) == 1 and (tmp_path / "r.jsonl").read_text() == "a\nb\n"
