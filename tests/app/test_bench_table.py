"""The report's benchmark table: per tier, robot and method, the VLM's SR with its Wilson interval
beside the oracle's and the random policy's, and the scenes' mean difficulty, from a synthetic
results.jsonl of the bench protocol's jobs."""

from __future__ import annotations

import csv

import pytest

from apvlm.app.bench_table import bench_markdown, bench_rows
from apvlm.app.jobs import Job, protocol_jobs
from apvlm.app.report import write_report
from apvlm.core.bench_sets import write_manifest
from apvlm.core.stats import wilson_interval
from apvlm.records.results import ResultsFile, ResultsLine
from apvlm.records.version import SCHEMA_VERSION
from bench_set_files import scene_text, write_set

SPEC = "openai:gpt-4o"
# scene -> (tier, difficulty table)
SCENES = {
    "easy-01": ("tin_upright", 'tier = "easy"\ndifficulty = { panda = 1, ur5e = 2 }\n'),
    "easy-02": ("golfball_mug", 'tier = "easy"\ndifficulty = { panda = 3, ur5e = 2 }\n'),
    "hard-01": ("mug_inclined", 'tier = "hard"\ndifficulty = { panda = 4 }\n'),
}
# (vlm, robot) -> the scenes it answered
WINS = {
    (SPEC, "panda"): {"easy-01", "easy-02"},
    (SPEC, "ur5e"): {"easy-01"},
    ("oracle", "panda"): {"easy-01", "easy-02", "hard-01"},
    ("oracle", "ur5e"): {"easy-01", "easy-02"},
    ("random", "panda"): {"easy-02"},
    ("random", "ur5e"): set(),
}


def _line(job: Job, success: bool) -> ResultsLine:
    metrics = dict(
        tlp=1.0, pe=0.1, oe_deg=5.0, oracle_hit=success, iterations=3, moves=2, vlm_calls=5, tokens_in=0,
        tokens_out=0, cost_usd=0.0, unpriced_calls=0, cache_hits=0, duration_s=1.0,
    )  # fmt: skip
    return ResultsLine.model_validate(
        dict(
            schema_version=SCHEMA_VERSION, apvlm_version="0", scene=job.scene.partition("/")[2], robot=job.robot,
            vlm=job.vlm, seed=job.seed, action_space=job.method, mode=job.mode, query="q?", success=success,
            answer="a" if success else "", confidence=0.9, best_guess="", termination="answered",
            wall_time_s=1.0, config=dict(max_iterations=10, confidence_threshold=0.7, max_reasks=2, on_refused="reask"),
            metrics=metrics, key=job.key, method=job.method, job=job.as_dict(), episode_dir=f"episodes/{job.key}", n_steps=3,
        )
    )  # fmt: skip


@pytest.fixture
def bench_results(bench_root, tmp_path):
    """A results folder of the bench protocol's jobs on a three-scene set, won as :data:`WINS` says."""
    write_set(bench_root, {s: scene_text(p, name=s, fields=f) for s, (p, f) in SCENES.items()})
    out = tmp_path / "out"
    results = ResultsFile(out / "results.jsonl")
    for job in protocol_jobs("bench", vlm=SPEC):
        results.append(_line(job, job.scene.partition("/")[2] in WINS[(job.vlm, job.robot)]))
    return out


def _by_cell(rows):
    return {(r["tier"], r["robot"]): r for r in rows}


def test_the_table_gives_each_tier_robot_and_method_beside_the_ceiling_and_the_floor(bench_results):
    rows, left_out = bench_rows(ResultsFile(bench_results / "results.jsonl").load(), method_rank=lambda m: (0, m))
    assert left_out == []
    assert [(r["tier"], r["robot"]) for r in rows] == [
        (t, r) for t in ("easy", "hard", "all") for r in ("panda", "ur5e")
    ]
    assert {(r["vlm"], r["method"], r["mode"], r["agent"]) for r in rows} == {(SPEC, "3Dx", "two-call", "")}
    expected = {  # (successes, n, oracle SR, random SR, scenes, mean difficulty)
        ("easy", "panda"): (2, 2, 1.0, 0.5, 2, 2.0),
        ("easy", "ur5e"): (1, 2, 1.0, 0.0, 2, 2.0),
        ("hard", "panda"): (0, 1, 1.0, 0.0, 1, 4.0),
        ("hard", "ur5e"): (0, 1, 0.0, 0.0, 1, None),  # no scene gives ur5e a difficulty
        ("all", "panda"): (2, 3, 1.0, 1 / 3, 3, 8 / 3),
        ("all", "ur5e"): (1, 3, 2 / 3, 0.0, 3, 2.0),
    }
    for cell, row in _by_cell(rows).items():
        wins, n, oracle, random, scenes, difficulty = expected[cell]
        assert (row["successes"], row["n"], row["scenes"]) == (wins, n, scenes), cell
        assert row["sr"] == pytest.approx(wins / n) and (row["sr_lo"], row["sr_hi"]) == wilson_interval(wins, n)
        assert row["oracle_sr"] == pytest.approx(oracle) and row["random_sr"] == pytest.approx(random), cell
        assert row["oracle_n"] == row["random_n"] == n
        assert row["difficulty"] == (None if difficulty is None else pytest.approx(difficulty)), cell


@pytest.mark.slow
def test_the_report_writes_the_table_its_csv_and_its_plot(bench_results):
    written = write_report(bench_results)
    md = written["markdown"].read_text(encoding="utf-8")
    assert "## Benchmark: per tier, beside the ceiling and the floor" in md and "`apvlm-bench-v1`" in md
    lo, hi = wilson_interval(2, 3)
    assert f"| **all** | panda | 3Dx | 3 | 3 | 0.67 [{lo:.2f}, {hi:.2f}] | 1.00 | 0.33 | 2.67 |" in md
    assert "| hard | ur5e | 3Dx | 1 | 1 | 0.00 [0.00, 0.79] | 0.00 | 0.00 | – |" in md
    assert md.index("## Benchmark") < md.index(f"## panda, VLM `{SPEC}`")  # the headline comes first
    with open(written["bench"], encoding="utf-8") as file:
        table = _by_cell(list(csv.DictReader(file)))
    assert float(table[("easy", "ur5e")]["sr"]) == 0.5 and table[("hard", "ur5e")]["difficulty"] == ""
    assert any(p.name == "plot_bench_openai-gpt-4o_two-call.png" and p.stat().st_size for p in written["plots"])


def test_the_oracle_alone_is_its_own_ceiling_and_a_scene_that_no_longer_loads_is_named(bench_results, bench_root):
    lines = [r for r in ResultsFile(bench_results / "results.jsonl").load() if r.vlm != SPEC]
    rows, _ = bench_rows(lines, method_rank=lambda m: (0, m))
    assert {r["vlm"] for r in rows} == {"oracle"} and all(r["oracle_sr"] == r["sr"] for r in rows)
    hard = bench_root / "apvlm-bench-v1" / "hard-01.toml"
    hard.write_text(hard.read_text() + "\n# edited\n")
    rows, left_out = bench_rows(lines, method_rank=lambda m: (0, m))
    assert {r["tier"] for r in rows} == {"easy", "all"} and _by_cell(rows)[("all", "panda")]["n"] == 2
    assert len(left_out) == 1 and "hard-01.toml differs from its digest" in left_out[0]
    md = bench_markdown(rows, left_out, lines=lines)
    assert "- **Left out**: 1 scene(s) named by these results no longer load" in md and "hard-01.toml" in md
    write_manifest(hard.parent)  # the set regenerated: its scenes are back
    assert {r["tier"] for r in bench_rows(lines, method_rank=lambda m: (0, m))[0]} == {"easy", "hard", "all"}
