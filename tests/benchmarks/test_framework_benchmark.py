"""The pieces of benchmarks/framework.py on tiny cases: its instant server answers apvlm's own
OpenAI client with replies the reply models accept, its subprocess runner and record reading."""

from __future__ import annotations

import importlib.util
import random
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from apvlm.episode.actions import action_space, make_grid
from apvlm.episode.loop import reply_models
from apvlm.vlm import AnalyzerReply, Outcome, Request, make_client
from apvlm.vlm.schema import provider_schema

_PATH = Path(__file__).parents[2] / "benchmarks" / "framework.py"
_SPEC = importlib.util.spec_from_file_location("framework_benchmark", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
bench = sys.modules["framework_benchmark"] = importlib.util.module_from_spec(_SPEC)  # dataclasses look it up
_SPEC.loader.exec_module(bench)


@pytest.fixture
def server():
    s = bench.InstantServer()
    yield s
    s.close()


@pytest.mark.parametrize("space", ["3Dx", "3Dxy", "3DC", "2DA", "2DNA", "3DD"])
def test_replies_are_valid_actions_of_every_space_and_never_answers(space):
    grid = make_grid(action_space(space), np.eye(4))
    policy, one_call = reply_models(action_space(space), grid)
    rng = random.Random(0)
    for _ in range(20):
        assert policy.model_validate(bench.valid_reply(provider_schema(policy), rng)).as_policy()
        reply = one_call.model_validate(bench.valid_reply(provider_schema(one_call), rng))
        assert not reply.answerable and reply.action is not None
    verdict = AnalyzerReply.model_validate(bench.valid_reply(provider_schema(AnalyzerReply), rng))
    assert not verdict.answerable and verdict.confidence == 0


def test_the_replies_follow_the_seed():
    schema = provider_schema(reply_models(action_space("3Dx"), make_grid(action_space("3Dx"), np.eye(4)))[0])
    draws = [[bench.valid_reply(schema, random.Random(seed)) for _ in range(5)] for seed in (0, 0, 1)]
    assert draws[0] == draws[1] != draws[2]


def test_the_server_answers_apvlms_openai_client_and_notes_each_request(server):
    client = make_client("openai:gpt-4o", env={"OPENAI_API_KEY": "sk-bench", "OPENAI_BASE_URL": server.base_url})
    client.preflight()
    image = np.zeros((48, 64, 3), np.uint8)
    for _ in range(2):
        request = Request("analyzer", {"query": "What is in the mug?"}, [(image, "view")], reply_model=AnalyzerReply)
        record = client.complete(request)
        assert record.outcome is Outcome.OK, record.error
        assert not record.reply_as(AnalyzerReply).answerable
    assert [name for _, name in server.arrivals] == ["AnalyzerReply", "AnalyzerReply"]
    assert server.arrivals[0][0] <= server.arrivals[1][0]
    server.reset()
    assert server.arrivals == []


def test_iterations_subtract_the_calls_of_each_step():
    t0 = datetime(2026, 1, 1, tzinfo=UTC)

    def call(at_s, latency_s):
        return {"started_at": (t0 + timedelta(seconds=at_s)).isoformat(), "latency_s": latency_s}

    record = {
        "steps": [
            {"calls": [call(0.0, 0.1), call(0.2, 0.1)]},
            {"calls": [call(1.0, 0.5)]},
            {"calls": [call(1.5, 0.1)]},  # the last view: judged, no iteration after it
        ]
    }
    walls, own = bench.iterations(record)
    assert walls == pytest.approx([1.0, 0.5])
    assert own == pytest.approx([0.8, 0.0])


def test_run_child_gives_wall_time_and_peak_memory_and_raises_with_stderr(tmp_path):
    child = bench.run_child([sys.executable, "-c", "x = bytearray(64 << 20)"], {}, cwd=str(tmp_path))
    assert child.peak_rss_mib >= 64 and child.wall_s > 0 and child.worker_peaks_mib == {}
    with pytest.raises(RuntimeError, match="(?s)exited 3:.*boom"):
        bench.run_child([sys.executable, "-c", "import sys; print('boom', file=sys.stderr); sys.exit(3)"], {}, cwd=".")


def test_spread_is_min_and_median_rounded():
    assert bench.spread([3.0, 1.0, 2.0, 10.0]) == {"min": 1.0, "median": 2.5}
    assert bench.spread([0.123456], 3) == {"min": 0.123, "median": 0.123}
