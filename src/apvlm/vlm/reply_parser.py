"""Tolerant parsing of a model's reply text into a reply model; never raises.

Providers with structured output return clean JSON; others (Ollama models, vLLM without guided
decoding, a human at a terminal) wrap it in code fences or prose, use single quotes, or leave a
trailing comma. :func:`parse_reply` finds the first JSON object it can repair and validates it;
a failure comes back as a one-line reason suited to show the model when asking again.
"""

from __future__ import annotations

import ast
import json
import re
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from apvlm.vlm.redaction import one_line

__all__ = ["ParseResult", "parse_reply", "MAX_REPLY_CHARS"]

MAX_REPLY_CHARS = 200_000
"""Longer replies are refused unread: no sane reply to these prompts is that long."""

# Brace matching is linear per start; bounding starts and scanned length keeps adversarial
# replies ("{{{{..." a megabyte long) from costing seconds.
_MAX_SCAN_CHARS = 50_000
_MAX_STARTS = 8
_MAX_LITERAL_EVAL_CHARS = 20_000
_FENCE = re.compile(r"```[A-Za-z0-9_-]*\s*\n?(.*?)```", re.DOTALL)
_TRAILING_COMMA = re.compile(r",\s*([}\]])")


@dataclass(frozen=True)
class ParseResult:
    """The outcome of parsing one reply.

    Attributes:
        reply: The validated reply, or None when parsing or validation failed.
        data: The JSON object found (even if it failed validation), or None.
        error: One-line reason for the failure, or None on success.
    """

    reply: BaseModel | None
    data: dict[str, Any] | None
    error: str | None

    @property
    def ok(self) -> bool:
        """Whether a valid reply was found."""
        return self.reply is not None


def parse_reply(text: str | None, model: type[BaseModel]) -> ParseResult:
    """Find a JSON object in ``text`` and validate it as ``model``.

    Args:
        text: The raw reply text (may be None or empty).
        model: The reply model class to validate against.

    Returns:
        A :class:`ParseResult`; never raises.
    """
    try:
        return _parse(text, model)
    except Exception as exc:
        return ParseResult(None, None, one_line(f"unparseable reply ({type(exc).__name__})"))


def _parse(text: str | None, model: type[BaseModel]) -> ParseResult:
    if text is None or not text.strip():
        return ParseResult(None, None, "empty reply")
    if len(text) > MAX_REPLY_CHARS:
        return ParseResult(None, None, f"reply too long ({len(text)} characters)")
    data = _find_object(text)
    if data is None:
        return ParseResult(None, None, "no JSON object found in the reply")
    try:
        return ParseResult(model.model_validate(data), data, None)
    except ValidationError as exc:
        return ParseResult(None, data, _summarise(exc))


def _find_object(text: str) -> dict[str, Any] | None:
    for candidate in _candidates(text):
        value = _load(candidate)
        if isinstance(value, dict):
            return value
        if isinstance(value, list) and len(value) == 1 and isinstance(value[0], dict):
            return value[0]
    return None


def _candidates(text: str):
    yield text.strip()
    for match in _FENCE.finditer(text[:_MAX_SCAN_CHARS]):
        yield match.group(1).strip()
    yield from _balanced_objects(text[:_MAX_SCAN_CHARS])


def _balanced_objects(text: str):
    start = text.find("{")
    starts = 0
    while start != -1 and starts < _MAX_STARTS:
        starts += 1
        end = _matching_brace(text, start)
        if end is None:
            # An unclosed object (a truncated reply) cannot be repaired reliably; stop here.
            return
        yield text[start : end + 1]
        start = text.find("{", end + 1)


def _matching_brace(text: str, start: int) -> int | None:
    depth = 0
    quote: str | None = None
    escaped = False
    for i in range(start, len(text)):
        ch = text[i]
        if quote:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
            if depth == 0:
                return i
    return None


def _load(candidate: str) -> Any:
    if not candidate.startswith(("{", "[")):
        return None
    for attempt in (candidate, _TRAILING_COMMA.sub(r"\1", candidate)):
        try:
            return json.loads(attempt)
        except (ValueError, RecursionError):
            pass
    if len(candidate) <= _MAX_LITERAL_EVAL_CHARS:
        # Python-style dicts: single quotes, True/False/None. literal_eval builds only literals.
        try:
            return ast.literal_eval(_TRAILING_COMMA.sub(r"\1", candidate))
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            pass
    return None


def _summarise(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors(include_url=False)[:6]:
        loc = ".".join(str(p) for p in err.get("loc", ())) or "reply"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    more = exc.error_count() - len(parts)
    if more > 0:
        parts.append(f"and {more} more")
    return one_line("invalid reply: " + "; ".join(parts), max_len=600)
