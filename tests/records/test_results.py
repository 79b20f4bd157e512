"""results.jsonl: one reader, the first line of a key wins, torn lines are skipped, foreign lines refused."""

from __future__ import annotations

import json

import pytest

from apvlm.records.episode import read_episode
from apvlm.records.errors import RecordError, RecordVersionError
from apvlm.records.results import ResultsFile, ResultsLine

pytestmark = pytest.mark.slow  # every test reads lines of an episode that the module's fixture runs


@pytest.fixture(scope="module")
def line(episode_dir) -> ResultsLine:
    return ResultsLine.from_record(
        read_episode(episode_dir),
        key="k1",
        method="3DD",
        job={"scene": "mug_inclined", "method": "3DD"},
        episode_dir="episodes/k1",
    )


def test_a_line_is_the_records_summary_without_steps(line, episode_dir):
    record = read_episode(episode_dir)
    data = json.loads(line.to_line())
    assert "steps" not in data and "trajectory" not in data and "grid" not in data and "layout" not in data
    assert data["n_steps"] == len(record.steps) and data["schema_version"] == record.schema_version
    assert data["metrics"] == record.metrics.model_dump(mode="json")
    assert list(data) == sorted(data)  # sorted keys, compact
    assert ResultsLine.model_validate_json(line.to_line()) == line


def test_append_then_read_back(line, tmp_path):
    results = ResultsFile(tmp_path / "results.jsonl")
    results.append(line)
    results.append(line.model_copy(update={"key": "k2"}))
    assert [r.key for r in results.load()] == ["k1", "k2"]
    assert results.done_keys() == {"k1", "k2"}


def test_duplicate_keys_keep_the_first_line(line, tmp_path):
    results = ResultsFile(tmp_path / "results.jsonl")
    first = line.model_copy(update={"answer": "first", "success": True})
    later = line.model_copy(update={"answer": "later", "success": False})
    other = line.model_copy(update={"key": "k2"})
    for item in (first, other, later):
        results.append(item)
    loaded = results.load()
    assert [r.key for r in loaded] == ["k1", "k2"]  # file order of first appearance
    assert loaded[0].answer == "first" and loaded[0].success is True


def test_torn_lines_are_counted_and_repaired(line, tmp_path):
    path = tmp_path / "results.jsonl"
    path.write_text(line.to_line() + "\n" + line.to_line()[:40], encoding="utf-8")
    read = ResultsFile(path).read()
    assert len(read.lines) == 1 and read.torn == 1
    assert ResultsFile(path).repair() == 1
    assert path.read_text(encoding="utf-8") == line.to_line() + "\n"


def test_a_line_of_another_version_is_refused(line, tmp_path):
    path = tmp_path / "results.jsonl"
    data = json.loads(line.to_line())
    del data["schema_version"]
    path.write_text(json.dumps(data) + "\n", encoding="utf-8")
    with pytest.raises(RecordVersionError, match=r"results.jsonl: line 1: record schema version none"):
        ResultsFile(path).load()


def test_a_line_missing_a_field_names_it(line, tmp_path):
    path = tmp_path / "results.jsonl"
    data = json.loads(line.to_line())
    del data["metrics"]["tlp"]
    path.write_text(json.dumps(data) + "\n", encoding="utf-8")
    with pytest.raises(RecordError, match=r"line 1: field metrics\.tlp"):
        ResultsFile(path).load()


def test_no_file_is_no_lines(tmp_path):
    assert ResultsFile(tmp_path / "results.jsonl").read().lines == []
