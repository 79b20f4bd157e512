"""The cache serves hits without requests, and no key reaches any record, file or error."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apvlm.vlm import (
    AnalyzerReply,
    Budget,
    Cache,
    CallLog,
    MissingKeyError,
    Outcome,
    Request,
    UsageMeter,
    make_client,
    read_call_log,
)
from apvlm.vlm.redaction import scrub
from fake_servers import FAKE_KEY, GOOD_ANALYZER, chat_reply, messages_reply, openai_error


def request(query="What is inside the mug?", image=None):
    image = np.full((32, 32, 3), 7, np.uint8) if image is None else image
    return Request("analyzer", {"query": query}, [image], reply_model=AnalyzerReply)


def openai_client(server, clock, **kwargs):
    return make_client(
        "openai:gpt-4o",
        base_url=server.base_url,
        env={"OPENAI_API_KEY": FAKE_KEY},
        sleep=clock.sleep,
        clock=clock,
        **kwargs,
    )


@pytest.mark.slow
def test_cache_hit_sends_zero_requests(openai_server, fake_clock, tmp_path):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER))]
    cache = Cache(tmp_path / "cache")
    first = openai_client(openai_server, fake_clock, cache=cache).complete(request())
    assert first.ok and not first.cache_hit and len(openai_server.posts) == 1

    meter = UsageMeter()
    second = openai_client(openai_server, fake_clock, cache=cache, meter=meter).complete(request())
    assert second.ok and second.cache_hit and second.attempts == 0
    assert len(openai_server.posts) == 1  # no new request
    assert second.reply == first.reply and second.request_hash == first.request_hash
    assert meter.cache_hits == 1 and meter.cost_usd == 0.0

    # a different image is a different key
    other = openai_client(openai_server, fake_clock, cache=cache).complete(
        request(image=np.zeros((32, 32, 3), np.uint8))
    )
    assert not other.cache_hit and len(openai_server.posts) == 2


def test_read_only_and_off_modes(openai_server, fake_clock, tmp_path):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER))]
    ro = Cache(tmp_path / "c", mode="read-only")
    openai_client(openai_server, fake_clock, cache=ro).complete(request())
    assert not (tmp_path / "c").exists()
    rw = Cache(tmp_path / "c")
    openai_client(openai_server, fake_clock, cache=rw).complete(request())
    assert openai_client(openai_server, fake_clock, cache=ro).complete(request()).cache_hit
    off = Cache(tmp_path / "c", mode="off")
    assert not openai_client(openai_server, fake_clock, cache=off).complete(request()).cache_hit


def test_failures_are_not_cached(openai_server, fake_clock, tmp_path):
    openai_server.script = [openai_error(400, "bad")]
    cache = Cache(tmp_path / "cache")
    assert openai_client(openai_server, fake_clock, cache=cache).complete(request()).outcome is Outcome.BAD_REQUEST
    assert list((tmp_path / "cache").rglob("*.json")) == []


def test_cache_key_ignores_the_api_key(openai_server, fake_clock, tmp_path):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER))]
    a = make_client("openai:gpt-4o", base_url=openai_server.base_url, env={"OPENAI_API_KEY": "sk-aaaaaaaaaaaa"})
    b = make_client("openai:gpt-4o", base_url=openai_server.base_url, env={"OPENAI_API_KEY": "sk-bbbbbbbbbbbb"})
    pa, pb = a.prepare(request()), b.prepare(request())
    assert a.hash_of(pa, backend="openai", model="gpt-4o") == b.hash_of(pb, backend="openai", model="gpt-4o")


def test_key_never_written_anywhere(openai_server, anthropic_server, fake_clock, tmp_path):
    cache = Cache(tmp_path / "cache")
    log = CallLog(tmp_path / "run")
    openai_server.script = [
        chat_reply(json.dumps(GOOD_ANALYZER)),
        openai_error(401, f"Incorrect API key provided: {FAKE_KEY}. Authorization: Bearer {FAKE_KEY}"),
        openai_error(500, f"upstream said x-api-key={FAKE_KEY}"),
    ]
    client = openai_client(openai_server, fake_clock, cache=cache, max_retries=1)
    anthropic_server.script = [messages_reply(GOOD_ANALYZER)]
    claude = make_client(
        "anthropic:claude-sonnet-4-5",
        base_url=anthropic_server.base_url,
        env={"ANTHROPIC_API_KEY": FAKE_KEY},
        cache=cache,
    )
    records = [
        client.complete(request("a")),
        client.complete(request("b")),
        client.complete(request("c")),
        claude.complete(request("d")),
    ]
    assert [r.outcome for r in records] == [Outcome.OK, Outcome.AUTH_ERROR, Outcome.SERVER_ERROR, Outcome.OK]
    for record in records:
        log.append(record)
        assert "SECRET" not in record.model_dump_json()
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) >= 3
    for path in files:
        assert b"SECRET" not in path.read_bytes(), path
    assert [r.request_hash for r in read_call_log(tmp_path / "run")] == [r.request_hash for r in records]
    with pytest.raises(MissingKeyError) as info:
        make_client("gemini:gemini-2.5-flash", env={"OPENAI_API_KEY": FAKE_KEY})
    assert "SECRET" not in str(info.value)


@pytest.mark.parametrize(
    "text",
    [
        f"Authorization: Bearer {FAKE_KEY}",
        "https://x/v1?key=AIzaSyA-1234567890abcdefghij&alt=json",
        "{'x-api-key': 'sk-ant-api03-abcdefghijklmnop'}",
        "api_key=hunter2hunter2",
    ],
)
def test_scrub_removes_key_shapes(text):
    out = scrub(text)
    for secret in ("SECRET", "AIzaSy", "abcdefghijklmnop", "hunter2"):
        assert secret not in out


def test_budget_stops_cleanly(openai_server, fake_clock):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER), tokens=(600, 100))]
    meter = UsageMeter()
    client = openai_client(openai_server, fake_clock, meter=meter, budget=Budget(max_tokens=1000))
    outcomes = [client.complete(request(str(i))).outcome for i in range(4)]
    assert outcomes == [Outcome.OK, Outcome.OK, Outcome.BUDGET_EXCEEDED, Outcome.BUDGET_EXCEEDED]
    assert len(openai_server.posts) == 2
    assert meter.tokens == 1400 and meter.calls == 4 and meter.outcomes["budget_exceeded"] == 2


def test_usd_budget_shared_by_clients(openai_server, fake_clock):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER), tokens=(1_000_000, 0))]
    meter, budget = UsageMeter(), Budget(max_usd=2.0)
    a = openai_client(openai_server, fake_clock, meter=meter, budget=budget)
    b = openai_client(openai_server, fake_clock, meter=meter, budget=budget)
    assert a.complete(request("1")).cost_usd == pytest.approx(2.5)
    record = b.complete(request("2"))
    assert record.outcome is Outcome.BUDGET_EXCEEDED and record.attempts == 0
    assert "2 USD" in record.error


def test_call_log_skips_a_truncated_last_line(openai_server, fake_clock, tmp_path):
    openai_server.script = [chat_reply(json.dumps(GOOD_ANALYZER))]
    log = CallLog(tmp_path / "calls.jsonl")
    client = openai_client(openai_server, fake_clock)
    log.append(client.complete(request("a")))
    log.append(client.complete(request("b")))
    with open(log.path, "a") as f:
        f.write('{"backend": "openai", "mod')  # a run killed mid-write
    assert len(log.read()) == 2
