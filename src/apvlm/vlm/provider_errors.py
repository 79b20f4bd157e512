"""Classify the exceptions of the official SDKs into call outcomes.

The ``openai`` and ``anthropic`` SDKs share one error hierarchy shape (``APITimeoutError`` <
``APIConnectionError``, ``APIStatusError`` with ``status_code`` and ``response``), so one
function serves both, given the SDK module.
"""

from __future__ import annotations

import json
from types import ModuleType

from apvlm.vlm.call_record import Outcome
from apvlm.vlm.redaction import scrub
from apvlm.vlm.retry import Failure, parse_retry_after

__all__ = ["MalformedResponseError", "classify_sdk_error"]


class MalformedResponseError(Exception):
    """A 200 response whose body is not the expected shape (no choices, no content)."""


def classify_sdk_error(exc: Exception, sdk: ModuleType, *, secrets: tuple[str, ...]) -> Failure:
    """Map an SDK exception to a :class:`Failure`.

    Args:
        exc: What ``create`` raised.
        sdk: The ``openai`` or ``anthropic`` module.
        secrets: Keys to scrub from the message.
    """

    def msg(text: str) -> str:
        return scrub(text, secrets=secrets)

    if isinstance(exc, sdk.APITimeoutError):
        return Failure(Outcome.TIMEOUT, msg("request timed out"), retryable=True)
    if isinstance(exc, sdk.APIConnectionError):
        cause = exc.__cause__ or exc
        return Failure(
            Outcome.CONNECTION_ERROR,
            msg(f"connection failed: {type(cause).__name__}: {cause}"),
            retryable=True,
        )
    if isinstance(exc, sdk.APIStatusError):
        status = exc.status_code
        retry_after = parse_retry_after(getattr(exc.response, "headers", None))
        text = msg(f"HTTP {status}: {getattr(exc, 'message', exc)}")
        if status == 429:
            # OpenAI says 429 both for "slow down" and for "out of credits"; only the first
            # passes with time.
            if getattr(exc, "code", None) == "insufficient_quota":
                return Failure(Outcome.RATE_LIMITED, text, retryable=False)
            return Failure(Outcome.RATE_LIMITED, text, retryable=True, retry_after_s=retry_after)
        if status == 408:
            return Failure(Outcome.TIMEOUT, text, retryable=True, retry_after_s=retry_after)
        if status >= 500:
            return Failure(Outcome.SERVER_ERROR, text, retryable=True, retry_after_s=retry_after)
        if status in (401, 403):
            return Failure(Outcome.AUTH_ERROR, text)
        return Failure(Outcome.BAD_REQUEST, text)
    malformed = (MalformedResponseError, json.JSONDecodeError, sdk.APIResponseValidationError)
    if isinstance(exc, malformed):
        return Failure(
            Outcome.SERVER_ERROR, msg(f"malformed response from the server: {exc}"), retryable=True
        )
    return Failure(Outcome.INTERNAL_ERROR, msg(f"{type(exc).__name__}: {exc}"))
