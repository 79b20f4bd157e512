"""The VLM client: one ``complete`` that turns a :class:`Request` into a :class:`CallRecord`.

The flow of one call, the same for every backend: render the prompt and encode the images,
compute the request hash; serve a cache hit, or stop if the budget is spent; send with bounded
retries; remove the keys from each reply as it arrives (a server may echo one); parse the reply
and, if it is invalid, ask once more with the validation error shown, sending back the reply's
first :data:`~apvlm.vlm.call_record.STORED_REPLY_CHARS` characters as the record keeps them;
check and price the tokens; store successes in the cache. Whatever goes wrong on the way is the record's
``outcome``: :meth:`VLMClient.complete` does not raise. A success the cache cannot store stays a
success, reply and usage kept, with the reason in ``cache_error``.

Every call has a deadline (:data:`DEFAULT_CALL_DEADLINE_S` unless set): its requests, waits and
re-ask are all done by then, and a call still waiting for a reply at its deadline ends as a
``timeout``, however slowly the server trickles its bytes.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from apvlm.core.secrets import redact
from apvlm.vlm.cache import Cache
from apvlm.vlm.call_record import STORED_REPLY_CHARS, CallRecord, Outcome
from apvlm.vlm.conversation import Conversation, ImagePart, RawReply, TextPart, Transport, Turn
from apvlm.vlm.errors import RequestError
from apvlm.vlm.image import ImageEncoding
from apvlm.vlm.prompt import load_prompt
from apvlm.vlm.redaction import scrub
from apvlm.vlm.reply_parser import parse_reply
from apvlm.vlm.request import Request, check_params
from apvlm.vlm.retry import RetryPolicy, RetryResult, call_with_retries
from apvlm.vlm.schema import provider_schema, reply_format_text
from apvlm.vlm.usage import Budget, PriceTable, UsageMeter, believed_tokens

__all__ = ["VLMClient", "PreparedRequest", "request_hash", "DEFAULT_TIMEOUT_S", "DEFAULT_CALL_DEADLINE_S"]

DEFAULT_TIMEOUT_S = 60.0
"""Longest time of one HTTP request [s]: connecting, sending and receiving the whole reply."""

DEFAULT_CALL_DEADLINE_S = 120.0
"""Longest time of one call [s]: every request, retry wait and the re-ask together."""


@dataclass(frozen=True)
class PreparedRequest:
    """A request rendered for sending.

    Attributes:
        request: The original request.
        text: The rendered prompt text.
        conversation: The first user turn (text, then each caption and image).
        image_hashes: sha256 of each source image.
        params: Client defaults merged with the request's overrides.
        schema: The provider schema of the reply model.
    """

    request: Request
    text: str
    conversation: Conversation
    image_hashes: tuple[str, ...]
    params: dict[str, Any]
    schema: dict[str, Any]


def request_hash(
    *,
    backend: str,
    model: str,
    params: dict[str, Any],
    text: str,
    image_hashes: tuple[str, ...] | list[str],
    captions: tuple[str, ...] | list[str],
    image_encoding: ImageEncoding,
    schema: dict[str, Any],
) -> str:
    """Return the cache key of a request: sha256 over everything that shapes the reply.

    No key, header or URL enters it, so keys are safe to store and share.
    """
    payload = {
        "backend": backend,
        "model": model,
        "params": params,
        "text": text,
        "images": [{"sha256": h, "caption": c} for h, c in zip(image_hashes, captions, strict=True)],
        "image_encoding": asdict(image_encoding),
        "reply_schema": schema,
    }
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class VLMClient:
    """A VLM behind one backend.

    Args:
        transport: The backend (see :mod:`apvlm.vlm.openai_backend` and siblings).
        cache: Cache of successful calls, or None.
        retry: Retry bounds.
        timeout_s: Longest time of one request in [s], connect, send and the whole reply together.
        call_deadline_s: Longest time of one call in [s]: its requests, retry waits and re-ask.
        image: Image encoding settings.
        params: Default sampling parameters (``temperature``, ``max_tokens``, ``seed``, ...).
        prices: Price table; the default table if None.
        meter: Usage meter to add every call to (shared across a sweep); a new one if None.
        budget: Limits on ``meter``; calls past them return ``budget_exceeded``.
        sleep: Waits in [s] between retries (injected by tests).
        clock: Monotonic clock in [s] (injected by tests with ``sleep``).
        rng: Jitter source for back-off.
        secrets: Values removed from every reply and message besides the transport's own key
            (:func:`apvlm.vlm.make_client` gives the values of every provider's key variable).

    Attributes:
        secrets: The transport's key and ``secrets``: every value the client scrubs, in one place.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        cache: Cache | None = None,
        retry: RetryPolicy = RetryPolicy(),
        timeout_s: float = DEFAULT_TIMEOUT_S,
        call_deadline_s: float = DEFAULT_CALL_DEADLINE_S,
        image: ImageEncoding = ImageEncoding(),
        params: dict[str, Any] | None = None,
        prices: PriceTable | None = None,
        meter: UsageMeter | None = None,
        budget: Budget | None = None,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
        rng: np.random.Generator | None = None,
        secrets: tuple[str, ...] = (),
    ) -> None:
        self.transport = transport
        self.secrets = (*transport.secrets, *secrets)
        self.cache = cache
        self.retry = retry
        self.timeout_s = float(timeout_s)
        self.call_deadline_s = float(call_deadline_s)
        self.image = image
        self.params = check_params(params)
        self.prices = prices if prices is not None else PriceTable.default()
        self.meter = meter if meter is not None else UsageMeter()
        self.budget = budget
        self._sleep = sleep
        self._clock = clock
        self._rng = rng if rng is not None else np.random.default_rng()

    @property
    def backend(self) -> str:
        """Backend name, as recorded."""
        return self.transport.backend

    @property
    def model(self) -> str:
        """Model name, as recorded."""
        return self.transport.model

    @property
    def spec(self) -> str:
        """The spec string this client answers to, e.g. ``"openai:gpt-4o"``."""
        return f"{self.backend}:{self.model}" if self.model else self.backend

    def __repr__(self) -> str:
        return f"VLMClient({self.spec!r})"

    def preflight(self) -> None:
        """Check at the start of a run that the model exists and the key works.

        Raises:
            PreflightError: One line saying what is wrong (unknown model, bad key, no server).
        """
        self.transport.preflight(timeout_s=min(self.timeout_s, 30.0))

    def prepare(self, request: Request) -> PreparedRequest:
        """Render the prompt, encode the images and merge the parameters.

        Raises:
            RequestError: If an image file cannot be read or decoded.
        """
        schema = provider_schema(request.reply_model)
        variables = {**request.variables, "reply_format": reply_format_text(request.reply_model)}
        text = request.template.render(variables)
        parts: list[TextPart | ImagePart] = [TextPart(text)]
        hashes = []
        for number, item in enumerate(request.image_inputs, start=1):
            try:
                hashes.append(item.sha256())
            except OSError as exc:
                raise RequestError(f"cannot read image {number}: {exc.strerror}") from None
            caption = item.caption or f"Image {number}."
            parts.append(TextPart(caption))
            parts.append(ImagePart(item.encoded(self.image), self.image.detail))
        params = {**self.params, **request.params}
        conversation = (Turn("user", tuple(parts)),)
        return PreparedRequest(request, text, conversation, tuple(hashes), params, schema)

    def hash_of(self, prepared: PreparedRequest, *, backend: str, model: str) -> str:
        """The request hash of a prepared request for the given backend and model."""
        captions = [p.text for p in prepared.conversation[0].parts[1::2] if isinstance(p, TextPart)]
        return request_hash(
            backend=backend,
            model=model,
            params=prepared.params,
            text=prepared.text,
            image_hashes=prepared.image_hashes,
            captions=captions,
            image_encoding=self.image,
            schema=prepared.schema,
        )

    def complete(self, request: Request, *, deadline_s: float | None = None) -> CallRecord:
        """Make one call; never raises for anything that happens during it.

        Args:
            request: What to ask.
            deadline_s: A shorter deadline for this call in [s] than :attr:`call_deadline_s`
                (an episode's time left), or None.

        Returns:
            The call record; check ``record.outcome`` (``record.ok``) and read the reply with
            ``record.reply_as(request.reply_model)``.
        """
        started = datetime.now(UTC)
        t0 = self._clock()
        deadline = t0 + (self.call_deadline_s if deadline_s is None else min(self.call_deadline_s, deadline_s))
        base: dict[str, Any] = {
            "backend": self.backend,
            "model": self.model,
            "prompt_name": request.template.name,
            "prompt_hash": request.template.sha256,
            "request_hash": "",
            "variables": dict(request.variables),
            "params": {**self.params, **request.params},
            "started_at": started,
        }
        try:
            prepared = self.prepare(request)
            base["request_hash"] = self.hash_of(prepared, backend=self.backend, model=self.model)
            base["image_hashes"] = list(prepared.image_hashes)
            record = self._complete(prepared, base, t0, deadline)
        except RequestError as exc:
            record = self._finish(base, t0, outcome=Outcome.BAD_REQUEST, error=str(exc))
        except Exception as exc:
            error = scrub(f"{type(exc).__name__}: {exc}", secrets=self.secrets)
            record = self._finish(base, t0, outcome=Outcome.INTERNAL_ERROR, error=error)
        self.meter.add(record)
        return record

    # -- internals ---------------------------------------------------------------------------

    def _finish(self, base: dict[str, Any], t0: float, **fields: Any) -> CallRecord:
        fields.setdefault("latency_s", max(0.0, self._clock() - t0))
        replies = fields.pop("replies", 0)
        if "attempts" in fields:
            # Providers bill replies, not failed requests; a reply without believable usage is unpriced.
            if not replies:
                fields["cost_usd"] = 0.0
            elif not fields.get("usage_note"):
                fields["cost_usd"] = self._price(fields.get("tokens_in"), fields.get("tokens_out"))
        if fields.get("error"):
            fields["error"] = scrub(fields["error"], secrets=self.secrets)
        return CallRecord(**{**base, **fields})

    def _send(self, prepared: PreparedRequest, conversation: Conversation, deadline: float) -> RetryResult[RawReply]:
        transport = self.transport

        def send(timeout_s: float) -> RawReply:
            raw = transport.send(
                conversation,
                schema=prepared.schema,
                schema_name=prepared.request.reply_model.__name__,
                params=prepared.params,
                timeout_s=timeout_s,
            )
            # Before anything reads the reply (parser, re-ask, record, cache): a server may echo a key.
            raw.text = None if raw.text is None else redact(raw.text, self.secrets)
            raw.refusal = None if raw.refusal is None else redact(raw.refusal, self.secrets)
            return raw

        policy = self.retry if transport.retries else RetryPolicy(max_retries=0)
        return call_with_retries(
            send,
            transport.classify,
            policy=policy,
            timeout_s=self.timeout_s,
            deadline=deadline,
            sleep=self._sleep,
            clock=self._clock,
            rng=self._rng,
        )

    def _complete(self, prepared: PreparedRequest, base: dict[str, Any], t0: float, deadline: float) -> CallRecord:
        key = base["request_hash"]
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None:
                return hit.model_copy(
                    update={
                        "cache_hit": True,
                        "attempts": 0,
                        "retry_sleeps_s": [],
                        "started_at": base["started_at"],
                        "latency_s": max(0.0, self._clock() - t0),
                    }
                )
        if self.budget is not None:
            reason = self.budget.exhausted(self.meter)
            if reason:
                return self._finish(base, t0, outcome=Outcome.BUDGET_EXCEEDED, error=reason)

        tally = _Tally()
        conversation = prepared.conversation
        first = self._send(prepared, conversation, deadline)
        tally.add(first)
        if first.failure is not None:
            return self._finish(base, t0, **tally.fields(), outcome=first.failure.outcome, error=first.failure.message)
        raw = first.value
        assert raw is not None
        if raw.refusal is not None:
            return self._refused(base, t0, tally, raw)
        parsed = parse_reply(raw.text, prepared.request.reply_model)
        reasked = False
        if not parsed.ok:
            reasked = True
            reask = load_prompt("reask").render({"error": parsed.error or "invalid reply"})
            # The start of the reply, as the record keeps it: a 5 MB reply sent back would be a 5 MB paid request.
            conversation = conversation + (
                Turn("assistant", (TextPart((raw.text or "")[:STORED_REPLY_CHARS]),)),
                Turn("user", (TextPart(reask),)),
            )
            second = self._send(prepared, conversation, deadline)
            tally.add(second)
            if second.failure is not None:
                return self._finish(
                    base,
                    t0,
                    **tally.fields(),
                    reply_text=raw.text,
                    reasked=True,
                    outcome=second.failure.outcome,
                    error=f"{second.failure.message} (re-asking after: {parsed.error})",
                )
            raw = second.value
            assert raw is not None
            if raw.refusal is not None:
                return self._refused(base, t0, tally, raw, reasked=True)
            parsed = parse_reply(raw.text, prepared.request.reply_model)
            if not parsed.ok:
                return self._finish(
                    base,
                    t0,
                    **tally.fields(),
                    reply_text=raw.text,
                    reasked=True,
                    outcome=Outcome.INVALID_REPLY,
                    error=parsed.error,
                )
        assert parsed.reply is not None
        record = self._finish(
            base,
            t0,
            **tally.fields(),
            reply_text=raw.text,
            reasked=reasked,
            reply=parsed.reply.model_dump(mode="json"),
            outcome=Outcome.OK,
        )
        if self.cache is not None:
            try:
                self.cache.put(record)
            except OSError as error:  # the reply was paid for: keep it, and say it was not cached
                where = f" ({error.filename})" if error.filename else ""
                reason = scrub(f"{error.strerror or error}{where}", secrets=self.secrets)
                record = record.model_copy(update={"cache_error": reason})
        return record

    def _refused(
        self, base: dict[str, Any], t0: float, tally: _Tally, raw: RawReply, *, reasked: bool = False
    ) -> CallRecord:
        return self._finish(
            base,
            t0,
            **tally.fields(),
            reply_text=raw.text,
            reasked=reasked,
            outcome=Outcome.REFUSED,
            error=f"refused: {raw.refusal}",
        )

    def _price(self, tokens_in: int | None, tokens_out: int | None) -> float | None:
        return self.prices.cost(self.model, tokens_in, tokens_out, backend=self.backend)


class _Tally:
    """Requests, waits and believable tokens summed over the first request and the re-ask."""

    def __init__(self) -> None:
        self.attempts = 0
        self.sleeps: list[float] = []
        self.tokens_in: int | None = None
        self.tokens_out: int | None = None
        self.replies = 0
        self.usage_notes: list[str] = []

    def add(self, result: RetryResult[RawReply]) -> None:
        self.attempts += result.attempts
        self.sleeps.extend(result.sleeps_s)
        raw = result.value
        if raw is not None:
            self.replies += 1
            tokens_in, note_in = believed_tokens(raw.tokens_in, "input")
            tokens_out, note_out = believed_tokens(raw.tokens_out, "output")
            self.usage_notes.extend(n for n in (note_in, note_out) if n)
            if tokens_in is not None:
                self.tokens_in = (self.tokens_in or 0) + tokens_in
            if tokens_out is not None:
                self.tokens_out = (self.tokens_out or 0) + tokens_out

    def fields(self) -> dict[str, Any]:
        return {
            "attempts": self.attempts,
            "retry_sleeps_s": list(self.sleeps),
            "tokens_in": self.tokens_in,
            "tokens_out": self.tokens_out,
            "replies": self.replies,
            "usage_note": "; ".join(self.usage_notes) or None,
        }
