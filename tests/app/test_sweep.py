import json
import os
import signal
import subprocess
import sys
import time

import pytest

from apvlm.app.jobs import Job, load_sweep_file, protocol_jobs
from apvlm.app.report import write_report
from apvlm.app.sweep import REFERENCES_FOLDER, run_sweep
from apvlm.core.errors import ConfigError
from apvlm.records.episode import without_timing
from apvlm.records.results import ResultsFile

SWEEP = """
scenes = ["tin_upright", "mug_inclined"]
robots = ["panda"]
methods = ["NAP", "3DD"]
vlms = ["oracle"]
trials = 2
"""


def _by_key(folder):
    records = ResultsFile(folder / "results.jsonl").load()
    keys = [r.key for r in records]
    assert len(keys) == len(set(keys)), "an episode was recorded twice"
    return {r.key: without_timing(r) for r in records}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference")
    (folder / "sweep.toml").write_text(SWEEP)
    spec = load_sweep_file(folder / "sweep.toml")
    outcome = run_sweep(spec.jobs(), folder / "out")
    assert outcome.finished == 8 and outcome.failed == 0
    assert not (folder / "out" / REFERENCES_FOLDER).exists()  # the shared references last one run
    return folder / "out", spec


def test_protocols_have_the_papers_designs():
    table1 = protocol_jobs("table1", vlm="openai:gpt-4o")
    assert len(table1) == 160 and {j.robot for j in table1} == {"ur5"}  # Exp1's UR5 (CB3)
    assert {j.scene for j in table1} == {"tin_upright", "mug_inclined"}
    assert len({j.method for j in table1}) == 8 and {j.seed for j in table1} == set(range(10))
    exp2 = protocol_jobs("exp2", vlm="oracle", trials=2)
    assert len(exp2) == 3 * 2 * 2 and {j.method for j in exp2} == {"3Dx", "TGCSR"}
    assert {j.robot for j in exp2} == {"panda"}
    with pytest.raises(ConfigError, match="table1"):
        protocol_jobs("table2", vlm="oracle")
    with_llm = protocol_jobs("exp2", vlm="openai:gpt-4o", trials=1, llm="anthropic:claude-sonnet-4-5")
    assert {j.llm for j in with_llm if j.method == "TGCSR"} == {"anthropic:claude-sonnet-4-5"}
    assert {j.llm for j in with_llm if j.method == "3Dx"} == {None}
    assert len({j.key for j in with_llm + exp2}) == len(with_llm) + len(exp2)


def test_bad_sweep_files_name_the_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SWEEP.replace('"3DD"', '"4D"'))
    with pytest.raises(ConfigError, match=r"methods: .*4D"):
        load_sweep_file(path)
    path.write_text(SWEEP.replace("trials = 2", "trials = 0"))
    with pytest.raises(ConfigError, match="trials"):
        load_sweep_file(path)
    path.write_text(SWEEP + 'modes = ["one-call", "three-call"]\n')
    with pytest.raises(ConfigError, match=r"modes: unknown mode\(s\) \['three-call'\]; choose from \['two-call', "):
        load_sweep_file(path)
    path.write_text(SWEEP + 'modes = ["one-call"]\n')
    assert {j.mode for j in load_sweep_file(path).jobs()} == {"one-call"}


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_same_records(reference, tmp_path):
    ref_folder, spec = reference
    (tmp_path / "sweep.toml").write_text(SWEEP)
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "apvlm",
        "eval",
        "--sweep",
        str(tmp_path / "sweep.toml"),
        "--out",
        str(out),
        "--no-progress",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and len(results.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    partial = ResultsFile(results).load()
    assert 3 <= len(partial) < 8, "the kill must land mid-sweep"
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(partial)} of 8 episodes already" in rerun.stderr
    assert _by_key(out) == _by_key(ref_folder)
    assert set(_by_key(out)) == {j.key for j in spec.jobs()}


@pytest.mark.slow
def test_local_and_ray_give_the_same_records(reference, tmp_path):
    pytest.importorskip("ray")
    ref_folder, spec = reference
    outcome = run_sweep(spec.jobs(), tmp_path / "ray", executor="ray", workers=2)
    assert outcome.finished == 8 and outcome.failed == 0
    assert _by_key(tmp_path / "ray") == _by_key(ref_folder)


@pytest.mark.slow
def test_rerun_of_a_finished_sweep_runs_nothing(reference):
    ref_folder, spec = reference
    before = (ref_folder / "results.jsonl").read_text()
    outcome = run_sweep(spec.jobs(), ref_folder)
    assert outcome.finished == 0 and outcome.skipped_done == 8
    assert (ref_folder / "results.jsonl").read_text() == before


@pytest.mark.slow
def test_torn_last_line_is_dropped_and_its_episode_rerun(reference, tmp_path):
    ref_folder, spec = reference
    out = tmp_path / "torn"
    out.mkdir()
    lines = (ref_folder / "results.jsonl").read_text().splitlines()
    (out / "results.jsonl").write_text("\n".join(lines[:5]) + "\n" + lines[5][: len(lines[5]) // 2])
    reports = []
    outcome = run_sweep(spec.jobs(), out, on_progress=reports.append)
    assert outcome.skipped_done == 5 and outcome.finished == 3
    # progress comes as values: from what was done before, one report per recorded episode
    assert [(p.recorded, p.total) for p in reports] == [(5, 8), (6, 8), (7, 8), (8, 8)]
    assert reports[-1].successes == sum(json.loads(line)["success"] for line in lines)
    assert _by_key(out) == _by_key(ref_folder)


@pytest.mark.slow
def test_report_lays_out_table1_with_the_papers_numbers(reference):
    ref_folder, _ = reference
    written = write_report(ref_folder)
    md = written["markdown"].read_text()
    assert "### tin_upright" in md and "### mug_inclined" in md
    rows = [line for line in md.splitlines() if line.startswith("| NAP") or line.startswith("| 3DD")]
    assert len(rows) == 4
    nap_tin = next(line for line in md.split("### tin_upright")[1].splitlines() if line.startswith("| NAP"))
    assert "0.00 [0.00, 0.66] (paper: 0.00)" in nap_tin
    dd_tin = next(line for line in md.split("### tin_upright")[1].splitlines() if line.startswith("| 3DD"))
    assert "1.00 [0.34, 1.00] (paper: 0.80)" in dd_tin and "/2 (paper: 3)" in dd_tin
    header = written["csv"].read_text().splitlines()[0].split(",")
    assert {"sr", "sr_lo", "sr_hi", "tlp", "tlps", "pe", "oe", "osr_count", "paper_sr"} <= set(header)
    assert len(written["csv"].read_text().splitlines()) == 1 + 4
    assert "\\begin{tabular}" in written["latex"].read_text()
    assert len(written["plots"]) == 3 and all(p.stat().st_size > 1000 for p in written["plots"])


@pytest.mark.slow
def test_a_failing_episode_is_logged_and_the_others_finish(tmp_path):
    jobs = [Job("tin_upright", "panda", "NAP", "oracle", 0), Job("no_such_scene", "panda", "NAP", "oracle", 0)]
    outcome = run_sweep(jobs, tmp_path)
    assert outcome.finished == 1 and outcome.failed == 1
    errors = [json.loads(line) for line in (tmp_path / "errors.jsonl").read_text().splitlines()]
    assert errors[0]["key"] == jobs[1].key and "no_such_scene" in errors[0]["error"]


def test_cost_estimate_bounds_scale_with_the_sweep():
    from apvlm.app.estimate import estimate_cost

    (gpt,) = estimate_cost(protocol_jobs("table1", vlm="openai:gpt-4o"))
    assert gpt.episodes == 160 and 0 < gpt.low_usd < gpt.high_usd
    (half,) = estimate_cost(protocol_jobs("table1", vlm="openai:gpt-4o", trials=5))
    assert half.high_usd == pytest.approx(gpt.high_usd / 2)
    (oracle,) = estimate_cost(protocol_jobs("table1", vlm="oracle"))
    assert oracle.high_usd == 0.0
    (unknown,) = estimate_cost(protocol_jobs("exp2", vlm="openai-compatible:my-model"))
    assert unknown.high_usd is None


def test_the_estimate_counts_the_images_of_the_policys_history():
    from apvlm.app.estimate import estimate_cost, history_image_count
    from apvlm.vlm.usage import PriceTable

    # 10 moves: policy calls at steps 0..9; step t sees min(K, t - 1) earlier views: 0, 0, 1, 2, ..., 2
    assert history_image_count(2, 10) == 15 and history_image_count(0, 10) == 0 and history_image_count(5, 2) == 0
    (plain,) = estimate_cost(protocol_jobs("table1", vlm="openai:gpt-4o"))
    jobs = protocol_jobs("table1", vlm="openai:gpt-4o", agent={"history_images": 2})
    (history,) = estimate_cost(jobs)
    image = PriceTable.default().price("gpt-4o").cost(800, 0)
    moving = sum(1 for j in jobs if j.method != "NAP")  # Table I's AP-VLM episodes that ask a policy
    assert history.low_usd == plain.low_usd
    assert history.high_usd - plain.high_usd == pytest.approx(moving * 15 * image)
