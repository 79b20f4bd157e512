"""The records' exceptions: a record that cannot be read, or was written in another schema version."""

from __future__ import annotations

from apvlm.core.errors import ApvlmError

__all__ = ["RecordError", "RecordVersionError"]


class RecordError(ApvlmError):
    """A record file is missing, is not JSON, or lacks a field; the message names the file and the field."""


class RecordVersionError(RecordError):
    """A record was written in a schema version this apvlm does not read; the message names both versions."""
