"""``make_client``: a :class:`VLMClient` from a spec string such as ``openai:gpt-4o``.

Specs (as the README lists them): ``openai[:MODEL]`` (default ``gpt-4o``), ``openai-compatible:MODEL``
(needs ``base_url``), ``ollama:MODEL``, ``gemini:MODEL``, ``anthropic:MODEL``, ``human``,
``replay:PATH``. Keys are read from the given environment mapping only; a missing key or a
malformed spec raises at construction with one line naming what to set. The values of every
provider's key variable in that mapping (:data:`apvlm.core.secrets.KEY_VARIABLES`) are removed
from every reply and message of the client, whichever provider it talks to.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from apvlm.core.secrets import key_values
from apvlm.vlm.cache import Cache
from apvlm.vlm.client import DEFAULT_CALL_DEADLINE_S, DEFAULT_TIMEOUT_S, VLMClient
from apvlm.vlm.errors import MissingKeyError, UnknownBackendError, VlmConfigError
from apvlm.vlm.human_backend import HumanTransport
from apvlm.vlm.image import ImageEncoding
from apvlm.vlm.replay_backend import ReplayClient
from apvlm.vlm.retry import RetryPolicy
from apvlm.vlm.usage import Budget, PriceTable, UsageMeter

__all__ = ["make_client", "preload_backend", "PROVIDERS", "DEFAULT_PARAMS", "DEFAULT_OPENAI_MODEL"]

PROVIDERS = ("openai", "openai-compatible", "ollama", "gemini", "anthropic", "human", "replay")
DEFAULT_OPENAI_MODEL = "gpt-4o"
DEFAULT_PARAMS: dict[str, Any] = {"temperature": 0.0, "max_tokens": 1024}
"""Deterministic-as-possible sampling; pass ``params={"temperature": None}`` to drop one
(reasoning models such as o3 reject a temperature). The paper states no sampling settings;
temperature 0 and the trial's seed as sampling seed (:func:`apvlm.app.run.episode_client`) are
our choice, and ``--temperature`` on ``apvlm run`` and ``apvlm eval`` changes the temperature."""

OPENAI_URL = "https://api.openai.com/v1"
OLLAMA_URL = "http://localhost:11434/v1"
GEMINI_URL = "https://generativelanguage.googleapis.com/v1beta/openai/"
ANTHROPIC_URL = "https://api.anthropic.com"


def make_client(
    spec: str,
    *,
    base_url: str | None = None,
    cache: Cache | None = None,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    call_deadline_s: float = DEFAULT_CALL_DEADLINE_S,
    max_retries: int = 4,
    image: ImageEncoding = ImageEncoding(),
    params: Mapping[str, Any] | None = None,
    prices: PriceTable | None = None,
    meter: UsageMeter | None = None,
    budget: Budget | None = None,
    structured_output: bool = True,
    env: Mapping[str, str] = os.environ,
    stdin: TextIO | None = None,
    stdout: TextIO | None = None,
    image_dir: str | Path | None = None,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
    rng: np.random.Generator | None = None,
) -> VLMClient:
    """Build a client from a spec.

    Args:
        spec: ``provider[:model]`` as listed in the module docstring.
        base_url: API root overriding the provider's (required for ``openai-compatible``).
        cache: Cache of successful calls, or None.
        timeout_s: Longest time of one HTTP request in [s], connect, send and the whole reply
            together (a server trickling bytes cannot stretch it).
        call_deadline_s: Longest time of one call in [s]: every request, retry wait and the
            re-ask; a call past it ends as ``timeout``.
        max_retries: Retries after the first request on 429, 5xx, timeouts, connection errors.
        image: Image encoding (size, format, quality, OpenAI detail).
        params: Sampling parameters over :data:`DEFAULT_PARAMS` (a None value removes one).
        prices: Price table; the defaults if None.
        meter: Usage meter shared across episodes of a sweep; a new one if None.
        budget: Limits on the meter; calls past them return ``budget_exceeded``.
        structured_output: Ask the provider for schema-constrained JSON (``response_format``
            or a forced tool call); switch off for servers that reject it.
        env: Where keys and base URLs are read (``OPENAI_API_KEY``, ``ANTHROPIC_API_KEY``,
            ``GEMINI_API_KEY``, ``OPENAI_BASE_URL``, ``ANTHROPIC_BASE_URL``); every key variable's
            value in it is removed from the client's replies and messages.
        stdin: Input stream of the ``human`` backend (default ``sys.stdin``).
        stdout: Output stream of the ``human`` backend (default ``sys.stdout``).
        image_dir: Where the ``human`` backend writes images (default a new temp folder).
        sleep: Waits in [s] between retries (tests inject a fake).
        clock: Monotonic clock in [s] (tests inject a fake with ``sleep``).
        rng: Jitter source for back-off.

    Returns:
        The client.

    Raises:
        UnknownBackendError: Unknown provider, no model where one is required, or an empty model
            name after the colon (``openai:``).
        MissingKeyError: The key's environment variable is not set (the message names it).
        VlmConfigError: Another bad option (e.g. ``openai-compatible`` without ``base_url``, or a
            ``timeout_s`` / ``call_deadline_s`` that is not a positive finite number).
    """
    provider, colon, model = _split(spec)
    if provider not in PROVIDERS:
        hint = ""
        if provider in ("oracle", "random"):
            hint = f" ('{provider}' is played by the agent, not by a VLM client)"
        raise UnknownBackendError(
            f"unknown VLM provider {provider!r} in spec {spec!r}{hint}; valid: {', '.join(PROVIDERS)}"
        )
    defaults = dict(DEFAULT_PARAMS)
    if provider == "anthropic":
        defaults.pop("temperature")  # see apvlm.vlm.anthropic_backend
    merged = {**defaults, **dict(params or {})}
    common: dict[str, Any] = {
        "cache": cache,
        "retry": RetryPolicy(max_retries=max_retries),
        "timeout_s": timeout_s,
        "call_deadline_s": call_deadline_s,
        "image": image,
        "params": {k: v for k, v in merged.items() if v is not None},
        "prices": prices,
        "meter": meter,
        "budget": budget,
        "sleep": sleep,
        "clock": clock,
        "rng": rng,
        "secrets": key_values(env),
    }
    if max_retries < 0 or not 0 < timeout_s < math.inf or not 0 < call_deadline_s < math.inf:
        raise VlmConfigError(
            f"max_retries must be >= 0, timeout_s and call_deadline_s positive finite numbers "
            f"(got {max_retries}, {timeout_s}, {call_deadline_s})"
        )

    if provider == "human":
        human = HumanTransport(
            stdin=stdin if stdin is not None else sys.stdin,
            stdout=stdout if stdout is not None else sys.stdout,
            image_dir=image_dir,
        )
        return VLMClient(human, **common)
    if provider == "replay":
        if not model:
            raise UnknownBackendError("spec 'replay' needs a path: replay:RUN_DIR or replay:FILE.jsonl")
        return ReplayClient(model, **common)

    if colon and not model:  # "openai:" is a typo, not a request for the default model
        default = f", or {provider} alone for {DEFAULT_OPENAI_MODEL}" if provider == "openai" else ""
        raise UnknownBackendError(f"spec {spec!r} has an empty model name: write {provider}:MODEL{default}")
    if not model:
        if provider != "openai":
            raise UnknownBackendError(f"spec {spec!r} needs a model: {provider}:MODEL")
        model = DEFAULT_OPENAI_MODEL

    key: str | None
    key_var: str | None
    # The SDKs take seconds to import; load only the one in use.
    if provider == "anthropic":
        from apvlm.vlm.anthropic_backend import AnthropicTransport

        key = _key(env, "ANTHROPIC_API_KEY", spec)
        url = base_url or env.get("ANTHROPIC_BASE_URL") or ANTHROPIC_URL
        anthropic = AnthropicTransport(model=model, base_url=url, api_key=key, structured=structured_output)
        return VLMClient(anthropic, **common)

    if provider == "openai":
        key, key_var = _key(env, "OPENAI_API_KEY", spec), "OPENAI_API_KEY"
        url = base_url or env.get("OPENAI_BASE_URL") or OPENAI_URL
        max_tokens_field = "max_completion_tokens"
    elif provider == "gemini":
        key, key_var = _key(env, "GEMINI_API_KEY", spec), "GEMINI_API_KEY"
        url = base_url or GEMINI_URL
        max_tokens_field = "max_tokens"
    elif provider == "ollama":
        key, key_var = None, None
        url = base_url or OLLAMA_URL
        max_tokens_field = "max_tokens"
    else:  # openai-compatible
        if not base_url:
            raise VlmConfigError(f"spec {spec!r} needs a server: pass --base-url URL (e.g. http://localhost:8000/v1)")
        key = env.get("OPENAI_API_KEY") or None
        key_var = "OPENAI_API_KEY" if key else None
        url = base_url
        max_tokens_field = "max_tokens"
    from apvlm.vlm.openai_backend import OpenAITransport

    transport = OpenAITransport(
        backend=provider,
        model=model,
        base_url=url,
        api_key=key,
        key_var=key_var,
        structured=structured_output,
        max_tokens_field=max_tokens_field,
    )
    return VLMClient(transport, **common)


def preload_backend(spec: str) -> None:
    """Import the SDK the client of ``spec`` talks through, the slow part of :func:`make_client`
    (``openai`` takes about a second, most of it its ``types``): nothing for a spec without one.
    For a caller that has other work to do meanwhile (in another thread); an SDK that fails to
    import fails again, and is reported, in :func:`make_client`."""
    provider = _split(spec)[0]
    if provider == "anthropic":
        import apvlm.vlm.anthropic_backend
    elif provider in ("openai", "openai-compatible", "ollama", "gemini"):
        import apvlm.vlm.openai_backend  # noqa: F401


def _split(spec: str) -> tuple[str, str, str]:
    """A spec's provider (lower case), its colon (empty when there is none) and its model."""
    provider, colon, model = spec.strip().partition(":")
    return provider.strip().lower(), colon, model.strip()


def _key(env: Mapping[str, str], var: str, spec: str) -> str:
    value = env.get(var, "").strip()
    if not value:
        raise MissingKeyError(f"{var} is not set; set it to your API key to use {spec!r}")
    return value
