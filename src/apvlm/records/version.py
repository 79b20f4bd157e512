"""The records' schema version, and validation of a parsed record against its model.

Every record (``episode.json``, each line of ``results.jsonl``) carries ``schema_version``.
Version 1 is the untyped record of apvlm before this field existed (it has no
``schema_version``); version 2 is the typed record of :mod:`apvlm.records`. A record of any
other version is refused with one line naming the version found and the one expected, rather
than read half-way and failing later on a missing key.
"""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from apvlm.records.errors import RecordError, RecordVersionError

__all__ = ["SCHEMA_VERSION", "validate_record"]

SCHEMA_VERSION = 2

M = TypeVar("M", bound=BaseModel)


def validate_record(model: type[M], data: Any, *, source: str) -> M:
    """``data`` (parsed JSON) as ``model``, after checking its schema version.

    Args:
        model: The record model.
        data: The parsed JSON value.
        source: What to name in errors (a file, a file and line).

    Raises:
        RecordVersionError: ``data`` has no ``schema_version`` or another one.
        RecordError: ``data`` is not an object, or a field is missing or invalid (the first is named).
    """
    if not isinstance(data, dict):
        raise RecordError(f"{source}: not a record (a JSON object), but {type(data).__name__}")
    found = data.get("schema_version")
    if found != SCHEMA_VERSION:
        written = (
            "none, so version 1 (written by an apvlm from before versioned records)" if found is None else repr(found)
        )
        raise RecordVersionError(
            f"{source}: record schema version {written}; this apvlm reads version "
            f"{SCHEMA_VERSION}: rerun the episode or sweep, or read it with the apvlm that wrote it"
        )
    try:
        return model.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "the record"
        raise RecordError(f"{source}: field {where}: {first['msg']} ({error.error_count()} problem(s))") from None
