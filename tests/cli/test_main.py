"""The ``apvlm`` command prints what app/ returns: the header, each step, the summary, the record."""

import dataclasses
import json

import pytest

from apvlm.cli.main import main
from apvlm.episode.loop import AgentConfig
from bench_set_files import scene_text, write_set

AGENT_FIELDS = {f.name for f in dataclasses.fields(AgentConfig)}


@pytest.mark.slow
def test_run_prints_header_steps_summary_and_record(tmp_path, capsys):
    out = tmp_path / "ep"
    assert main(["run", "--scene", "tin_upright", "--action-space", "NAP", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "tin_upright: What is inside the tin? (robot panda, NAP, vlm oracle, seed 0)"
    assert lines[1].startswith("[step 0] camera at [-0.1, 0.3, 0.8]: ")
    summary = next(line for line in lines if line.startswith("tin_upright with oracle (NAP, two-call): answer "))
    record = json.loads((out / "episode.json").read_text())
    assert f"ended by {record['termination']} after 1 iteration(s) and 0 move(s)" in summary
    assert lines[-2:] == [f"record: {out / 'episode.json'}", f"page: {out / 'episode.html'}"]


@pytest.mark.slow
def test_a_baseline_summary_names_no_mode(tmp_path, capsys):
    assert main(["run", "--scene", "mug_inclined", "--action-space", "TGCSR", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "mug_inclined with oracle (TGCSR): answer " in out and "two-call" not in out


def test_llm_for_a_method_without_one_is_a_one_line_error(tmp_path, capsys):
    code = main(
        ["run", "--scene", "tin_upright", "--action-space", "3Dx", "--llm", "openai:gpt-4o", "--out", str(tmp_path)]
    )
    printed = capsys.readouterr()
    assert code == 2 and printed.out == ""
    assert printed.err == "apvlm: error: --llm is the language model of TGCSR TGCSR-abstain only; 3Dx takes none\n"


def test_a_protocol_without_vlm_says_it_runs_the_oracle_not_the_paper_model(tmp_path, capsys):
    assert main(["eval", "--protocol", "exp2", "--dry-run", "--out", str(tmp_path / "a")]) == 0
    printed = capsys.readouterr()
    notice = [line for line in printed.err.splitlines() if "oracle" in line]
    assert notice == [
        "apvlm eval: no --vlm given, so --protocol exp2 runs the ground-truth oracle (an upper bound that reads "
        "the simulator), not the paper's GPT-4o run; choose a model with --vlm, e.g. --vlm openai:gpt-4o"
    ]
    assert "30 episodes" in printed.out  # and it still runs, with no key: the quick start
    assert main(["eval", "--protocol", "exp2", "--vlm", "random", "--dry-run", "--out", str(tmp_path / "b")]) == 0
    assert "oracle" not in capsys.readouterr().err  # a chosen VLM needs no notice


def test_the_bench_protocol_without_vlm_says_it_runs_only_its_bounds(tmp_path, capsys):
    assert main(["eval", "--protocol", "bench", "--dry-run", "--out", str(tmp_path / "a")]) == 0
    printed = capsys.readouterr()
    assert printed.err.splitlines()[0] == (
        "apvlm eval: no --vlm given, so --protocol bench runs only its bounds, the ground-truth oracle and random; "
        "choose the model to measure with --vlm, e.g. --vlm openai:gpt-4o"
    )
    assert "240 episodes" in printed.out  # 60 scenes x 2 robots x 3Dx, with oracle and with random


def test_run_takes_the_labels_and_the_history_images_of_the_agent():
    from apvlm.cli.main import _agent_config, _parser

    def config(*flags):
        return _agent_config(_parser().parse_args(["run", "--scene", "tin_upright", *flags]))

    assert (config().labels, config().history_images) == ("xyz", 0)
    chosen = config("--labels", "xy", "--history-images", "3")
    assert (chosen.labels, chosen.history_images) == ("xy", 3)
    with pytest.raises(SystemExit):
        config("--history-images", "-1")
    with pytest.raises(SystemExit):
        config("--labels", "xyzw")


@pytest.mark.parametrize("command", ["run", "eval"])
def test_temperature_is_a_client_option_of_run_and_eval(command):
    from apvlm.cli.main import _client_options, _parser

    base = ["run", "--scene", "tin_upright"] if command == "run" else ["eval", "--protocol", "table1", "--out", "x"]
    assert "temperature" not in _client_options(_parser().parse_args(base))
    assert _client_options(_parser().parse_args([*base, "--temperature", "0.7"]))["temperature"] == 0.7
    with pytest.raises(SystemExit):
        _parser().parse_args([*base, "--temperature", "2.5"])


def test_run_and_eval_take_the_same_agent_flags_and_only_given_ones_count(tmp_path):
    from apvlm.cli.main import _agent_config, _agent_flags, _parser

    parser = _parser()
    commands = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]

    def agent_flags(name):
        return {o for a in commands[name].complete()._actions for o in a.option_strings if a.dest in AGENT_FIELDS}

    assert agent_flags("run") == agent_flags("eval") >= {"--budget", "--max-iterations", "--mode", "--confidence"}
    args = parser.parse_args(["eval", "--protocol", "table1", "--budget", "verdicts", "--out", str(tmp_path)])
    assert _agent_flags(args) == {"budget": "verdicts"} and args.tlp == "ready"
    args = parser.parse_args(["run", "--scene", "tin_upright", "--confidence", "0.9", "--max-reasks", "0"])
    assert _agent_config(args) == AgentConfig(confidence_threshold=0.9, max_reasks=0)


def test_a_bad_agent_setting_on_a_sweep_file_is_one_line(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text('scenes = ["tin_upright"]\nmethods = ["3Dx"]\n[agent]\nmode = "one-call"\n')
    assert main(["eval", "--sweep", str(sweep), "--dry-run", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "agent: mode is set per job" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--scene", "tin_upright"],
        ["eval", "--protocol", "exp2", "--dry-run"],
        ["demo"],
    ],
)
@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_folder_is_refused_not_the_current_folder(argv, out, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main([*argv, "--out", out])
    assert info.value.code == 2
    assert "argument --out: empty folder name" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written where the command was started


@pytest.mark.slow
def test_run_with_a_human_stops_at_the_end_of_input_with_one_line(tmp_path, capsys, monkeypatch):
    import io
    import sys
    import tempfile

    from apvlm.cli.exit_codes import ExitCode

    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # as `apvlm run --vlm human < /dev/null`
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    argv = ["run", "--scene", "tin_upright", "--action-space", "3DD", "--vlm", "human", "--out", str(tmp_path / "ep")]
    assert main(argv) == ExitCode.INTERRUPTED
    printed = capsys.readouterr()
    assert printed.out.count("===== apvlm request") == 1  # not the whole episode's prompts into the void
    assert printed.err.splitlines() == [
        "apvlm: --vlm human: input ended (end of file) at request 1 before a reply; stopped"
    ]
    assert list(tmp_path.glob("apvlm-human-*")) == []  # its temporary images are gone


@pytest.mark.parametrize(
    "command",
    [
        ["run", "--scene", "tin_upright", "--seed", "-5"],
        ["eval", "--protocol", "exp2", "--base-seed", "-5", "--dry-run", "--out", "o"],
    ],
)
def test_a_negative_seed_is_a_usage_error(command, capsys):
    # --seed -5 ran the episode setup into numpy's "expected non-negative integer" traceback
    with pytest.raises(SystemExit) as exit_info:
        main(command)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "must be at least 0, got -5" in err.splitlines()[-1]


def test_a_negative_base_seed_in_a_sweep_file_is_one_line_even_in_a_dry_run(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text('scenes = ["tin_upright"]\nmethods = ["3Dx"]\nbase_seed = -5\n')
    assert main(["eval", "--sweep", str(sweep), "--dry-run", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == f"apvlm: error: sweep file {sweep}: base_seed: Input should be greater than or equal to 0\n"


@pytest.mark.parametrize("kind", ["sweep", "scene"])
def test_a_sweep_or_scene_file_that_is_not_utf8_is_one_line(kind, tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'scenes = ["caf\xe9"]\nmethods = ["3Dx"]\n')
    command = (
        ["eval", "--sweep", str(path), "--dry-run", "--out", str(tmp_path / "o")]
        if kind == "sweep"
        else ["scenes", "--check", str(path)]
    )
    assert main(command) == 2
    err = capsys.readouterr().err
    assert err == f"apvlm: error: {kind} {'file ' if kind == 'sweep' else ''}{path}: not UTF-8 text (byte 14 is 0xe9)\n"


def test_scenes_check_names_the_field_of_a_scene_that_cannot_be(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text(
        'name = "far"\nquery = "What is inside the mug?"\nanswers = ["ball"]\n'
        '[[objects]]\nname = "mug"\nkind = "mug"\npos = [5.0, -3.0, 0.0]\n'
        '[[objects]]\nname = "ball"\nkind = "ball"\ninside = "mug"\ntarget = true\n'
    )
    assert main(["scenes", "--check", str(path)]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(f"apvlm: error: scene {path}: objects[0].pos: 5.83 m from the robot's base")
        and err.count("\n") == 1
    )


def test_scenes_lists_and_checks_a_sets_scenes_and_refuses_an_edited_one(bench_root, capsys):
    folder = write_set(
        bench_root,
        {
            "easy-01": scene_text("tin_upright", name="easy-01", fields='tier = "easy"\n'),
            "hard-01": scene_text("mug_inclined", name="hard-01", fields='tier = "hard"\n'),
        },
    )
    assert main(["scenes", "--set", "apvlm-bench-v1"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"{'apvlm-bench-v1/easy-01':24s} easy   What is inside the tin?",
        f"{'apvlm-bench-v1/hard-01':24s} hard   What is inside the mug?",
    ]
    assert main(["scenes", "--check", "apvlm-bench-v1/hard-01"]) == 0
    assert capsys.readouterr().out == "apvlm-bench-v1/hard-01: ok (hard-01: 3 objects, target 'ball')\n"
    (folder / "hard-01.toml").write_text(scene_text("mug_inclined", name="hard-01"))  # its tier taken out
    for argv in (["scenes", "--set", "apvlm-bench-v1"], ["scenes", "--check", "apvlm-bench-v1/hard-01"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("apvlm: error: benchmark set apvlm-bench-v1: hard-01.toml differs from its digest")
        assert err.count("\n") == 1
    assert main(["scenes", "--set", "apvlm-bench-v2"]) == 2
    assert (
        capsys.readouterr().err == "apvlm: error: no benchmark set 'apvlm-bench-v2'; the sets are ['apvlm-bench-v1']\n"
    )


@pytest.mark.slow
def test_bad_results_lines_are_skipped_with_a_warning_by_report_and_resume(tmp_path, capsys):
    # A results line that is not UTF-8 was a traceback that blocked resuming; `42` stopped both.
    sweep, out = tmp_path / "s.toml", tmp_path / "sweep"
    sweep.write_text('scenes = ["tin_upright"]\nmethods = ["NAP"]\n')
    assert main(["eval", "--sweep", str(sweep), "--no-progress", "--out", str(out)]) == 0
    results = out / "results.jsonl"
    good = results.read_bytes()
    results.write_bytes(good + b"42\n" + b'{"key": "caf\xe9"}\n')
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warnings == [
        f"apvlm report: warning: skipped {results} line 2: not a record (a JSON object), but int",
        f"apvlm report: warning: skipped {results} line 3: not UTF-8 text (byte 12 is 0xe9)",
    ]
    assert main(["eval", "--sweep", str(sweep), "--no-progress", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert (
        f"apvlm eval: warning: dropped {results} line 3: not UTF-8 text (byte 12 is 0xe9); kept in {results}.dropped"
        in err
    )
    assert "1 of 1 episodes already in" in err  # the good line still counts: nothing runs again
    assert results.read_bytes() == good and (out / "results.jsonl.dropped").read_bytes() == b'42\n{"key": "caf\xe9"}\n'
