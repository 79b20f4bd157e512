"""The call log appends whole lines and does not sync each one (see apvlm.vlm.call_log)."""

import datetime
import os

from apvlm.vlm import CallLog, CallRecord, read_call_log


def test_the_call_log_appends_whole_lines_without_syncing(tmp_path, monkeypatch):
    synced: list[int] = []
    monkeypatch.setattr(os, "fsync", synced.append)
    log = CallLog(tmp_path)
    started = datetime.datetime(2026, 1, 1, tzinfo=datetime.UTC)
    records = [
        CallRecord(
            backend="openai",
            model="m",
            prompt_name="policy",
            prompt_hash="p",
            request_hash=str(i),
            started_at=started,
            outcome="ok",
        )
        for i in range(3)
    ]
    for record in records:
        log.append(record)
    assert synced == [] and read_call_log(tmp_path) == records
