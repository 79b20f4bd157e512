"""Fixtures of the VLM tests: the fake provider servers (see fake_servers.py) and a fake clock."""

from __future__ import annotations

import pytest

from fake_servers import FakeAnthropic, FakeClock, FakeOpenAI


@pytest.fixture
def openai_server():
    server = FakeOpenAI(models={"gpt-4o", "local-model"})
    yield server
    server.close()


@pytest.fixture
def anthropic_server():
    server = FakeAnthropic(models={"claude-sonnet-4-5"})
    yield server
    server.close()


@pytest.fixture
def fake_clock() -> FakeClock:
    return FakeClock()
