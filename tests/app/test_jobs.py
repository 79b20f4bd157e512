"""Jobs carry their agent settings: validated once, defaults left out of the key, run as given."""

from __future__ import annotations

import dataclasses

import pytest

from apvlm.app.jobs import Job, agent_settings, load_sweep_file, protocol_jobs
from apvlm.cli.main import main
from apvlm.core.errors import ConfigError, SceneError
from apvlm.episode.loop import AgentConfig
from bench_set_files import scene_text, write_set

SWEEP = """
scenes = ["tin_upright"]
robots = ["ur5e"]
methods = ["3Dx", "NBV"]
trials = 2
"""


def _job(**agent) -> Job:
    return Job("tin_upright", "ur5e", "3Dx", "oracle", 0, agent=agent_settings(agent))


def test_settings_at_their_defaults_leave_the_job_and_its_key_as_they_were():
    plain = Job("tin_upright", "ur5e", "3Dx", "oracle", 0)
    assert _job(budget="moves", max_iterations=10) == plain and _job(budget="moves").key == plain.key
    assert "__agent-" not in plain.key and plain.as_dict()["agent"] == {}
    # every field of AgentConfig but mode, named at its default, is dropped: new fields included
    defaults = {f.name: getattr(AgentConfig(), f.name) for f in dataclasses.fields(AgentConfig) if f.name != "mode"}
    assert agent_settings(defaults) == ()


def test_other_settings_change_the_key_and_reach_the_agent():
    job = _job(budget="verdicts", max_reasks=0)
    assert job.agent == (("budget", "verdicts"), ("max_reasks", 0)) and hash(job) == hash(
        _job(max_reasks=0, budget="verdicts")
    )
    assert job.key.startswith(Job("tin_upright", "ur5e", "3Dx", "oracle", 0).key + "__agent-")
    assert job.key != _job(budget="verdicts").key
    assert job.as_dict()["agent"] == {"budget": "verdicts", "max_reasks": 0}
    assert job.agent_config() == AgentConfig(budget="verdicts", max_reasks=0)
    one_call = dataclasses.replace(job, mode="one-call")
    assert one_call.agent_config().mode == "one-call" and one_call.agent_config().budget == "verdicts"


def test_mode_and_unknown_settings_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"mode is set per job \(modes = \[\.\.\.\] or --mode\)"):
        agent_settings({"mode": "one-call"})
    with pytest.raises(ConfigError, match=r"unknown setting\(s\) \['iterations'\]"):
        agent_settings({"iterations": 5})


def test_a_sweep_files_agent_table_reaches_every_job(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP + '\n[agent]\nbudget = "verdicts"\nconfidence_threshold = 1\n')
    jobs = load_sweep_file(path).jobs()
    assert len(jobs) == 4 and {j.agent for j in jobs} == {(("budget", "verdicts"), ("confidence_threshold", 1.0))}
    assert {j.agent_config().max_verdicts for j in jobs} == {10}
    path.write_text(SWEEP + '\n[agent]\nbudget = "actions"\n')
    with pytest.raises(ConfigError) as caught:
        load_sweep_file(path)
    assert str(caught.value) == f"sweep file {path}: agent: budget: Input should be 'moves' or 'verdicts'"
    path.write_text(SWEEP + "\n[agent]\nmax_iteration = 5\n")
    with pytest.raises(ConfigError, match=r"^sweep file .*: agent: unknown setting\(s\) \['max_iteration'\]; choose"):
        load_sweep_file(path)


def test_run_job_runs_the_jobs_settings(monkeypatch, tmp_path):
    import apvlm.app.run as run_module
    from apvlm.app.sweep import run_job

    seen = []

    class Stop(Exception):
        pass

    def fake_run_one(options, **kwargs):
        seen.append(options.agent)
        raise Stop

    monkeypatch.setattr(run_module, "run_one", fake_run_one)
    job = dataclasses.replace(_job(budget="verdicts", max_iterations=4), mode="one-call")
    with pytest.raises(Stop):
        run_job(job, str(tmp_path))
    assert seen == [AgentConfig(mode="one-call", budget="verdicts", max_iterations=4)]


def test_protocols_take_agent_settings_and_the_estimate_follows_the_budget():
    from apvlm.app.estimate import estimate_cost

    moves = protocol_jobs("table1", vlm="openai:gpt-4o", trials=1)
    verdicts = protocol_jobs("table1", vlm="openai:gpt-4o", trials=1, agent={"budget": "verdicts"})
    assert {j.agent for j in verdicts} == {(("budget", "verdicts"),)} and {j.agent for j in moves} == {()}
    (m,) = estimate_cost(moves)
    (v,) = estimate_cost(verdicts)
    assert m.low_usd == v.low_usd and m.high_usd > v.high_usd  # one verdict and one policy call more per move budget


def _bench_set(root):
    return write_set(
        root,
        {
            "easy-01": scene_text("tin_upright", name="easy-01"),
            "easy-02": scene_text("golfball_mug", name="easy-02"),
            "hard-01": scene_text("mug_inclined", name="hard-01"),
        },
    )


def test_the_bench_protocol_runs_its_set_on_both_robots_beside_the_oracle_and_random(bench_root):
    with pytest.raises(
        SceneError, match=r"^protocol bench: no benchmark set 'apvlm-bench-v1' is installed \(the sets: none\)$"
    ):
        protocol_jobs("bench", vlm="oracle")
    _bench_set(bench_root)
    scenes = ["apvlm-bench-v1/easy-01", "apvlm-bench-v1/easy-02", "apvlm-bench-v1/hard-01"]
    jobs = protocol_jobs("bench", vlm="openai:gpt-4o")
    assert len(jobs) == 3 * 2 * 3  # scenes x robots x (the VLM, oracle, random), 3Dx, one trial
    assert sorted({j.scene for j in jobs}) == scenes and {j.robot for j in jobs} == {"panda", "ur5e"}
    assert {j.method for j in jobs} == {"3Dx"} and {j.seed for j in jobs} == {0}
    assert {j.vlm for j in jobs} == {"openai:gpt-4o", "oracle", "random"}
    cells = {(j.scene, j.robot, j.method) for j in jobs}
    assert all(sum(1 for j in jobs if (j.scene, j.robot, j.method) == c) == 3 for c in cells)  # the same jobs thrice
    assert len({j.key for j in jobs}) == len(jobs)

    for spec in ("oracle", "random"):  # the VLM is a bound: run once, not twice
        alone = protocol_jobs("bench", vlm=spec, trials=2, methods=["3Dx", "2DA"])
        assert len(alone) == len(set(alone)) == 3 * 2 * 2 * 2 * 2
        assert {j.vlm for j in alone} == {"oracle", "random"} and {j.method for j in alone} == {"3Dx", "2DA"}
    # --methods replaces a paper protocol's methods too
    assert {j.method for j in protocol_jobs("table1", vlm="oracle", methods=["3Dx"])} == {"3Dx"}
    with pytest.raises(ConfigError, match="unknown method '4D'"):
        protocol_jobs("bench", vlm="oracle", methods=["4D"])


def test_a_sweep_file_may_name_a_set_for_all_its_scenes(bench_root, tmp_path):
    _bench_set(bench_root)
    path = tmp_path / "sweep.toml"
    path.write_text('scenes = ["apvlm-bench-v1", "tin_upright"]\nmethods = ["3Dx"]\n')
    jobs = load_sweep_file(path).jobs()
    assert [j.scene for j in jobs] == [
        "apvlm-bench-v1/easy-01",
        "apvlm-bench-v1/easy-02",
        "apvlm-bench-v1/hard-01",
        "tin_upright",
    ]


def test_the_bench_protocol_refuses_an_edited_set_and_lists_its_episodes(bench_root, tmp_path, capsys):
    folder = _bench_set(bench_root)
    out = tmp_path / "out"
    assert main(["eval", "--protocol", "bench", "--dry-run", "--methods", "3Dx", "2DA", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "apvlm eval --dry-run: 24 episodes, 0 already done" in captured.out  # 3 scenes x 2 robots x 2 x 2
    (folder / "hard-01.toml").write_text((folder / "hard-01.toml").read_text() + "\n# edited\n")
    with pytest.raises(SceneError, match="^benchmark set apvlm-bench-v1: hard-01.toml differs from its digest"):
        protocol_jobs("bench", vlm="oracle")
    assert main(["eval", "--protocol", "bench", "--dry-run", "--out", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[1].startswith("apvlm: error: benchmark set apvlm-bench-v1: hard-01.toml differs")
