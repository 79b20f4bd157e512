"""The report's rows: the one summariser's statistics under the report's column names, with the paper's numbers."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from apvlm.app.jobs import PROTOCOLS, Job, protocol_jobs
from apvlm.app.report import MAX_PLOTTED_SCENES, footnotes, oe_bounds_deg, report_rows, write_report
from apvlm.core.errors import ConfigError
from apvlm.records.results import ResultsFile, ResultsLine
from apvlm.records.version import SCHEMA_VERSION
from apvlm.viewer import write_sweep_page
from bench_set_files import scene_text, write_set


def _line(
    key: str,
    *,
    method: str,
    success: bool,
    tlp: float,
    oe_deg: float,
    wall: float,
    approach: float | None = 0.5,
    budget: str | None = None,
    agent: dict | None = None,
    implausible_usage_calls: int = 0,
    job: Job | None = None,
) -> ResultsLine:
    """A results line; with ``job``, of that job (its scene, robot, VLM, seed and key)."""
    config = dict(max_iterations=10, confidence_threshold=0.7, max_reasks=2, on_refused="reask")
    if budget is not None:
        config["budget"] = budget
    metrics = dict(
        tlp=tlp,
        approach_length=approach,
        reasks=1,
        pe=0.1,
        oe_deg=oe_deg,
        oracle_hit=success,
        pe_goal=0.3,
        oe_deg_goal=0.0,
        oracle_hit_goal=False,
        iterations=3,
        moves=2,
        vlm_calls=5,
        tokens_in=100,
        tokens_out=20,
        cost_usd=0.01,
        unpriced_calls=0,
        implausible_usage_calls=implausible_usage_calls,
        cache_hits=0,
        duration_s=1.0,
    )
    return ResultsLine.model_validate(
        dict(
            schema_version=SCHEMA_VERSION,
            apvlm_version="0",
            scene=job.scene if job else "tin_upright",
            robot=job.robot if job else "ur5e",
            vlm=job.vlm if job else "oracle",
            seed=job.seed if job else 0,
            action_space=method,
            mode=job.mode if job else "two-call",
            query="q?",
            success=success,
            answer="cube" if success else "",
            confidence=0.9 if success else 0.0,
            best_guess="",
            termination="answered" if success else "max_iterations",
            wall_time_s=wall,
            config=config,
            metrics=metrics,
            reference=dict(kind="best-view", pose=dict(position=(0.1, 0.5, 0.3), quat_wxyz=(0.0, 1.0, 0.0, 0.0))),
            key=key,
            method=method,
            job=job.as_dict() if job else {"agent": agent or {}},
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
    assert row["tlp"] == 2.5 and row["tlps"] == 1.5 and row["oe"] == 20.0 and row["wall"] == 3.0  # ready: +0.5 m
    assert row["tokens"] == 120.0 and row["calls"] == 5.0 and row["steps_success"] == 3.0
    assert row["tlp_sd"] == pytest.approx(2**0.5)
    assert row["paper_sr"] == 0.8 and row["paper_osr_count"] == 10 and row["reasks"] == 1.0
    assert row["budget"] == "10 verdicts"  # a record from before the option ran with verdicts, and says so
    assert rows[0]["oe"] is None and rows[0]["oe_sd"] is None  # as the paper: no OE for a space that only looks down
    home = report_rows(lines, tlp="home")[1]
    assert home["tlp"] == 2.0 and home["tlps"] == 1.0 and home["tlp_convention"] == "home"


def test_other_agent_settings_are_other_rows():
    lines = [
        _line("a", method="3Dx", success=True, tlp=1.0, oe_deg=10.0, wall=2.0, budget="moves"),
        _line(
            "b",
            method="3Dx",
            success=False,
            tlp=3.0,
            oe_deg=30.0,
            wall=4.0,
            budget="verdicts",
            agent={"budget": "verdicts"},
        ),
    ]
    rows = report_rows(lines)
    assert [(r["agent"], r["budget"], r["n"]) for r in rows] == [
        ("", "10 moves", 1),
        ("budget=verdicts", "10 verdicts", 1),
    ]


def test_the_oe_bounds_are_what_35_degree_turns_give():
    b = oe_bounds_deg()
    a = np.deg2rad(35.0)
    # R_x(a) R_y(a): trace cos a + cos a + cos^2 a, angle arccos((trace - 1) / 2)
    xy = np.rad2deg(np.arccos((2 * np.cos(a) + np.cos(a) ** 2 - 1) / 2))
    assert b["x_from_down"] == pytest.approx(35.0) and b["xy_from_down"] == pytest.approx(xy)
    assert b["xy_from_down"] == pytest.approx(49.1, abs=0.05) and b["x_between"] == pytest.approx(70.0)
    assert 95.0 < b["xy_between"] < 96.0 and b["xy_between"] < 133.66  # the paper's largest OE mean
    assert oe_bounds_deg(0.0)["xy_between"] == pytest.approx(0.0, abs=1e-6)


def test_footnotes_name_the_tlp_convention_and_where_it_differs():
    ready, home = footnotes("ready"), footnotes("home")
    assert set(ready) == {"sr", "tlp", "tlps", "pe", "oe", "osr", "reasks"}
    assert (
        "`ready`" in ready["tlp"]
        and "0.82" in ready["tlp"]
        and "`home`" in home["tlp"]
        and "--tlp ready" in home["tlp"]
    )
    assert "49.1°" in ready["oe"] and "133.66°" in ready["oe"] and "11 of 10" in ready["osr"]


def test_tgcsrs_budget_is_its_question_rounds_not_moves():
    lines = [
        _line("a", method="3Dx", success=True, tlp=1.0, oe_deg=10.0, wall=2.0, budget="moves"),
        _line("t", method="TGCSR", success=False, tlp=0.0, oe_deg=0.0, wall=1.0, budget="moves"),
    ]
    budgets = {r["method"]: r["budget"] for r in report_rows(lines)}
    assert budgets == {"3Dx": "10 moves", "TGCSR": "10 rounds"}


def test_the_reference_view_is_a_choice_the_report_names(tmp_path):
    lines = [_line("a", method="3Dx", success=True, tlp=1.0, oe_deg=35.0, wall=2.0)]
    best, goal = report_rows(lines)[0], report_rows(lines, reference="goal")[0]
    assert (best["reference"], best["pe"], best["oe"], best["osr_count"]) == ("best-view", 0.1, 35.0, 1)
    assert (goal["reference"], goal["pe"], goal["oe"], goal["osr_count"]) == ("goal", 0.3, 0.0, 0)
    assert "most pixels" in footnotes(reference="best-view")["pe"] and "[goal]" in footnotes(reference="goal")["pe"]
    results = ResultsFile(tmp_path / "results.jsonl")
    results.append(lines[0])
    write_report(tmp_path, reference="goal")
    md = (tmp_path / "summary.md").read_text()
    assert "**Reference view** (PE, OE, OSR): `goal`" in md and "--reference best-view" in md
    with pytest.raises(ConfigError, match="reference must be one of best-view, goal"):
        write_report(tmp_path, reference="home")


def test_calls_with_token_counts_that_cannot_be_true_are_named(tmp_path):
    results = ResultsFile(tmp_path / "results.jsonl")
    results.append(_line("a", method="3Dx", success=True, tlp=1.0, oe_deg=5.0, wall=2.0, implausible_usage_calls=2))
    results.append(_line("b", method="3Dx", success=True, tlp=1.0, oe_deg=5.0, wall=2.0, implausible_usage_calls=1))
    write_report(tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert (
        "- **Token counts**: 3 call(s) got token counts from the server that cannot be true (negative, or above "
        "10,000,000 per reply); they count as unknown, so the tokens and cost columns are lower bounds"
    ) in md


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


@pytest.mark.slow
@pytest.mark.parametrize(("scenes", "plotted"), [(MAX_PLOTTED_SCENES, True), (MAX_PLOTTED_SCENES + 1, False)])
def test_a_group_of_more_scenes_than_a_plot_can_show_gets_no_per_scene_plots(tmp_path, scenes, plotted):
    results = ResultsFile(tmp_path / "results.jsonl")
    for i in range(scenes):
        job = Job(scene=f"scene{i:02d}", robot="panda", method="3Dx", vlm="oracle", seed=0)
        results.append(_line(job.key, method="3Dx", success=True, tlp=1.0, oe_deg=1.0, wall=1.0, job=job))
    plots = write_report(tmp_path)["plots"]
    assert isinstance(plots, list)
    assert sorted(p.name for p in plots) == (
        [
            "plot_sr_panda_oracle_two-call.png",
            "plot_steps_panda_oracle_two-call.png",
            "plot_tlp_panda_oracle_two-call.png",
        ]
        if plotted
        else []
    )


@pytest.mark.slow
def test_the_report_shows_every_paper_column_and_what_ran(tmp_path):
    results = ResultsFile(tmp_path / "results.jsonl")
    for line in (
        _line("a", method="3DxN", success=True, tlp=1.0, oe_deg=10.0, wall=2.0, budget="moves"),
        _line("b", method="NAP", success=False, tlp=0.0, oe_deg=0.0, wall=1.0, budget="moves"),
    ):
        results.append(line)
    written = write_report(tmp_path)
    md = written["markdown"].read_text(encoding="utf-8")
    header = md.split("### tin_upright")[0]
    for words in (
        "UR5 (CB3)",
        "**Robot**: ur5e (simulated)",
        "ground-truth baseline reading the simulator",
        "**Iteration budget**: 10 moves, each followed by an analyzer verdict (at most 11 verdicts)",
        "**TLP convention**: `ready`",
        "133.66°",
        "49.1°",
        "11 of 10 trials",
        "docs/metrics.md",
    ):
        assert words in header, words
    columns = next(line for line in md.splitlines() if line.startswith("| method"))
    for column in ("SR", "TLP (m)", "TLPS (m)", "PE (m)", "OE (deg)", "OSR", "re-asks"):
        assert column in columns
    dxn = next(line for line in md.splitlines() if line.startswith("| 3DxN"))
    cells = [c.strip() for c in dxn.split("|")[1:-1]]
    assert cells[3] == "1.50 ± 0.00 (paper: 0.96)" and cells[4] == "1.50 (paper: 0.95)"  # ready: 0.5 m approach
    assert cells[5].endswith("(paper: 0.08)") and cells[6].endswith("(paper: 56.22)")
    assert cells[7] == "1/1 (paper: 11 !)" and cells[9] == "1.0"
    nap = next(line for line in md.splitlines() if line.startswith("| NAP"))
    assert "0.50 ± 0.00 (paper: 0.82)" in nap and "– (paper: 0.00)" in nap and "(paper: –)" in nap  # no TLPS, no OE
    for note in ("sr", "tlp", "tlps", "pe", "oe", "osr", "reasks"):
        assert f"[^{note}]:" in md and f"[^{note}]" in columns
    tex = written["latex"].read_text(encoding="utf-8")
    assert (
        "3DxN & 1.00 [0.80] & \\{1.50, 1.50\\} [\\{0.96, 0.95\\}] & \\{0.10, 10.0\\} [\\{0.08, 56.22\\}] & 1 [11!]"
        in tex
    )
    assert "TLP convention: ready" in tex and "UR5" in tex
    home = write_report(tmp_path, tlp="home")["markdown"].read_text(encoding="utf-8")
    assert "**TLP convention**: `home`" in home and "| 1.00 ± 0.00 (paper: 0.96)" in home


def test_an_unknown_tlp_convention_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="'ready' or 'home'"):
        write_report(tmp_path, tlp="start")


# Every paper protocol's report at its default trial count, with perfect and zero cells: a
# synthetic results.jsonl stands for the sweep (no episode runs), each protocol's cells at the
# protocol's trials, one third perfect, one third zero, the rest partial. A perfect cell's Wilson
# interval once ended at 0.9999999999999999, its error bar was -1e-16 and matplotlib refused it,
# so the plots and sweep.html of a default `apvlm eval` were never written.
@pytest.mark.slow
@pytest.mark.parametrize("protocol", sorted(PROTOCOLS))
def test_every_protocol_reports_perfect_and_zero_cells_at_its_default_trials(protocol, tmp_path, request):
    if protocol == "bench":  # a set of the test's own stands in for the packaged one
        scenes = {
            f"{t}-01": scene_text("tin_upright", name=f"{t}-01", fields=f'tier = "{t}"\n') for t in ("easy", "hard")
        }
        write_set(request.getfixturevalue("bench_root"), scenes)
    spec = PROTOCOLS[protocol]
    jobs = protocol_jobs(protocol, vlm="oracle")  # the protocol's default trials
    cells = sorted({(j.scene, j.robot, j.vlm, j.method) for j in jobs})
    kind = {cell: ("perfect", "zero", "partial")[i % 3] for i, cell in enumerate(cells)}
    results = ResultsFile(tmp_path / "results.jsonl")
    for job in jobs:
        cell = kind[(job.scene, job.robot, job.vlm, job.method)]
        success = cell == "perfect" or (cell == "partial" and job.seed % 2 == 0)
        results.append(_line(job.key, method=job.method, success=success, tlp=1.0, oe_deg=5.0, wall=1.0, job=job))

    written = write_report(tmp_path)
    page = write_sweep_page(tmp_path)

    assert len(jobs) == len(cells) * spec["trials"]
    with open(written["csv"], encoding="utf-8") as file:
        rows = {(r["scene"], r["robot"], r["vlm"], r["method"]): r for r in csv.DictReader(file)}
    assert set(rows) == set(cells)
    for cell, row in rows.items():
        assert int(row["n"]) == spec["trials"]
        if kind[cell] == "perfect":
            assert float(row["sr"]) == float(row["sr_hi"]) == 1.0, cell
        if kind[cell] == "zero":
            assert float(row["sr"]) == float(row["sr_lo"]) == 0.0, cell
        assert 0.0 <= float(row["sr_lo"]) <= float(row["sr"]) <= float(row["sr_hi"]) <= 1.0, cell
    plots = written["plots"]
    kinds = {"sr", "tlp", "steps"} | ({"bench"} if protocol == "bench" else set())  # a tiered set's table and plot
    assert isinstance(plots, list) and {p.name.split("_")[1] for p in plots} == kinds
    assert ("bench" in written) == (protocol == "bench")
    assert all(p.stat().st_size > 0 for p in plots)
    html = page.read_text(encoding="utf-8")
    assert page.name == "sweep.html" and "100 %" in html and "0 %" in html
