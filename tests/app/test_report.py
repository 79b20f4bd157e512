"""The report's rows: the one summariser's statistics under the report's column names, with the paper's numbers."""

from __future__ import annotations

import pytest

from apvlm.app.report import report_rows, write_report
from apvlm.core.errors import ConfigError
from apvlm.records.results import ResultsFile, ResultsLine
from apvlm.records.version import SCHEMA_VERSION


def _line(key: str, *, method: str, success: bool, tlp: float, oe_deg: float, wall: float) -> ResultsLine:
    metrics = dict(
        tlp=tlp,
        pe=0.1,
        oe_deg=oe_deg,
        oracle_hit=success,
        iterations=3,
        moves=2,
        vlm_calls=5,
        tokens_in=100,
        tokens_out=20,
        cost_usd=0.01,
        unpriced_calls=0,
        cache_hits=0,
        duration_s=1.0,
    )
    return ResultsLine.model_validate(
        dict(
            schema_version=SCHEMA_VERSION,
            apvlm_version="0",
            scene="tin_upright",
            robot="ur5e",
            vlm="oracle",
            seed=0,
            action_space=method,
            mode="two-call",
            query="q?",
            success=success,
            answer="cube" if success else "",
            confidence=0.9 if success else 0.0,
            best_guess="",
            termination="answered",
            wall_time_s=wall,
            config=dict(max_iterations=10, confidence_threshold=0.7, max_reasks=2, on_refused="reask"),
            metrics=metrics,
            key=key,
            method=method,
            job={},
            episode_dir=f"episodes/{key}",
            n_steps=3,
        )
    )


def test_rows_use_the_report_column_names():
    lines = [
        _line("a", method="3Dx", success=True, tlp=1.0, oe_deg=10.0, wall=2.0),
        _line("b", method="3Dx", success=False, tlp=3.0, oe_deg=30.0, wall=4.0),
        _line("c", method="NAP", success=False, tlp=0.0, oe_deg=5.0, wall=1.0),
    ]
    rows = report_rows(lines)
    assert [r["method"] for r in rows] == ["NAP", "3Dx"]  # the paper's method order, not alphabetical
    row = rows[1]
    assert (row["n"], row["successes"], row["sr"], row["osr_count"]) == (2, 1, 0.5, 1)
    assert row["tlp"] == 2.0 and row["tlps"] == 1.0 and row["oe"] == 20.0 and row["wall"] == 3.0
    assert row["tokens"] == 120.0 and row["calls"] == 5.0 and row["steps_success"] == 3.0
    assert row["tlp_sd"] == pytest.approx(2**0.5)
    assert row["paper_sr"] == 0.8 and row["paper_osr_count"] == 10


def test_an_empty_folder_says_to_run_eval_first(tmp_path):
    with pytest.raises(ConfigError, match="apvlm eval"):
        write_report(tmp_path)


@pytest.mark.slow
def test_report_of_lines_written_by_the_results_file(tmp_path):
    results = ResultsFile(tmp_path / "results.jsonl")
    for line in (
        _line("a", method="3Dx", success=True, tlp=1.0, oe_deg=10.0, wall=2.0),
        _line("a", method="3Dx", success=False, tlp=9.0, oe_deg=90.0, wall=9.0),
    ):
        results.append(line)
    written = write_report(tmp_path)
    csv = written["csv"].read_text(encoding="utf-8").splitlines()
    assert len(csv) == 2  # the repeated key counts once (the first line)
    assert "| 3Dx | 1 | 1.00" in written["markdown"].read_text(encoding="utf-8")
