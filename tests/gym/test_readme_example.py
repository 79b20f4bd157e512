"""The README's bring-your-own-policy example runs as printed and leaves an ``apvlm run`` record."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from apvlm.records.episode import read_episode

README = Path(__file__).resolve().parents[2] / "README.md"


@pytest.mark.slow
def test_the_readme_policy_example_runs_and_records_its_episode(tmp_path, monkeypatch, capsys):
    code = re.search(r"<!-- readme-policy-example.*?```python\n(.*?)```", README.read_text(), re.S)
    assert code is not None, "README.md lost its policy example"
    monkeypatch.chdir(tmp_path)
    exec(compile(code.group(1), str(README), "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1].startswith("(1; 2.5; 3) None") and printed[-1].endswith(" 1.0")
    record = read_episode(tmp_path / "runs" / "my_policy" / "episode_000")
    assert record.success and record.termination == "answered" and record.action_space == "3Dx"
    assert record.grid is not None and record.layout is not None  # drawable without the simulator
