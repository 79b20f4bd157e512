"""The method registry: every name resolves, bad names name the choices, and every check reads it."""

import dataclasses

import pytest

from apvlm.app.estimate import estimate_cost
from apvlm.app.jobs import PROTOCOLS, load_sweep_file
from apvlm.core.errors import ConfigError
from apvlm.episode.actions import ACTION_SPACES
from apvlm.methods.registry import REGISTRY, GroundTruthPolicy, Method, Registry, ground_truth_policy, method

SWEEP = """
scenes = ["tin_upright"]
methods = ["3Dx", "MYP"]
vlms = ["oracle", "openai:gpt-4o"]
llm = "openai:gpt-4o-mini"
"""


def test_the_registry_holds_the_eight_spaces_and_the_baselines():
    assert REGISTRY.names == (*ACTION_SPACES, "TGCSR", "TGCSR-abstain", "NBV")
    assert REGISTRY.names_of("ap-vlm") == tuple(ACTION_SPACES)
    assert REGISTRY.names_of("baseline") == ("TGCSR", "TGCSR-abstain", "NBV")
    assert REGISTRY.policy_names == ("oracle", "random")
    for protocol in PROTOCOLS.values():
        assert set(protocol["methods"]) <= set(REGISTRY.names)


@pytest.mark.parametrize("name", REGISTRY.names)
def test_every_name_resolves_to_its_entry(name):
    entry = method(name)
    assert entry.name == name and name in REGISTRY and entry.description
    if entry.kind == "ap-vlm":
        assert entry.space is ACTION_SPACES[name] and entry.has_mode and not entry.takes_llm
        assert entry.calls_between_views == (name != "NAP")
    else:
        assert not entry.has_mode
    tgcsr = name.startswith("TGCSR")
    assert entry.takes_llm == tgcsr
    assert (entry.space is None) == tgcsr  # TGCSR's cameras are fixed: it moves on no space


def test_unknown_names_give_one_line_naming_the_choices():
    with pytest.raises(ConfigError) as error:
        method("4D")
    message = str(error.value)
    assert "\n" not in message and "'4D'" in message
    assert message.endswith("choose one of NAP 2DNA 2DA 3DD 3DC 3Dx 3DxN 3Dxy TGCSR TGCSR-abstain NBV")
    with pytest.raises(ConfigError, match="registered twice"):
        Registry([method("3Dx"), method("3Dx")], [])


def test_ground_truth_policies_are_the_simulator_specs():
    assert ground_truth_policy("oracle") == GroundTruthPolicy("oracle", ground_truth_policy("oracle").description)
    assert ground_truth_policy("random").name == "random"
    for spec in ("openai:gpt-4o", "human", "replay:runs/x", "oracle:x"):
        assert ground_truth_policy(spec) is None


@pytest.mark.slow
@pytest.mark.parametrize("name", REGISTRY.names)
def test_every_method_builds_its_ground_truth_clients(name, world_factory):
    world = world_factory("tin_upright")
    for policy in REGISTRY.policy_names:
        client = method(name).ground_truth_client(policy, world, world, seed=3)
        assert client.transport.backend == policy
        client.transport.close()


def test_a_ground_truth_backend_is_built_only_with_its_own_send(world_factory):
    from apvlm.methods.ground_truth import GroundTruthBackend

    with pytest.raises(TypeError, match="abstract method '?send"):  # its client would fail every call
        GroundTruthBackend("oracle", world_factory("tin_upright"))


def test_cli_choices_are_the_registry_names():
    from apvlm.app.worlds import ROBOTS
    from apvlm.cli.main import _parser

    parser = _parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    run = {a.dest: a for a in commands["run"].complete()._actions}
    assert tuple(run["action_space"].choices) == REGISTRY.names
    for name in ("run", "demo", "scenes"):
        robot = next(a for a in commands[name].complete()._actions if a.dest == "robot")
        assert tuple(robot.choices) == ROBOTS


def _my_planner() -> Method:
    return dataclasses.replace(method("NBV"), name="MYP", description="a test planner", calls_between_views=True)


def test_a_method_added_to_a_registry_copy_reaches_the_sweep_checks(tmp_path):
    copy = REGISTRY.with_method(_my_planner())
    assert copy.names == (*REGISTRY.names, "MYP") and "MYP" not in REGISTRY
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    with pytest.raises(ConfigError, match=r"methods: .*'MYP'.*TGCSR"):
        load_sweep_file(path)
    jobs = load_sweep_file(path, registry=copy).jobs(registry=copy)
    assert [j.method for j in jobs] == ["3Dx", "3Dx", "MYP", "MYP"]
    assert {j.llm for j in jobs} == {None}  # neither takes a language model
    # the cost estimate reads the copy too: MYP asks between views, so it costs as much as 3Dx
    paid = [j for j in jobs if j.vlm != "oracle"]
    with pytest.raises(ConfigError, match="MYP"):
        estimate_cost(paid)
    (estimate,) = estimate_cost(paid, registry=copy)
    (as_3dx,) = estimate_cost([paid[0], paid[0]], registry=copy)
    assert estimate.high_usd == pytest.approx(as_3dx.high_usd)
    (free,) = estimate_cost([j for j in jobs if j.vlm == "oracle"], registry=copy)
    assert free.high_usd == 0.0
    # and the jobs of a method that takes a language model get the sweep's llm
    with_llm = copy.with_method(dataclasses.replace(method("TGCSR"), name="MYL"))
    path.write_text(SWEEP.replace('"MYP"', '"MYL"'))
    jobs = load_sweep_file(path, registry=with_llm).jobs(registry=with_llm)
    assert {j.llm for j in jobs if j.method == "MYL"} == {"openai:gpt-4o-mini"}
    assert {j.llm for j in jobs if j.method == "3Dx"} == {None}


@pytest.mark.slow
def test_a_method_added_to_a_registry_copy_runs_in_a_sweep_and_is_recorded_by_its_name(tmp_path):
    from apvlm.app.sweep import run_job, run_sweep
    from apvlm.records.results import ResultsFile

    copy = REGISTRY.with_method(_my_planner())
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.replace('"oracle", "openai:gpt-4o"', '"oracle"').replace('"3Dx", ', ""))
    jobs = load_sweep_file(path, registry=copy).jobs(registry=copy)
    assert [(j.method, j.vlm) for j in jobs] == [("MYP", "oracle")]
    with pytest.raises(ConfigError, match="unknown method 'MYP'"):
        run_job(jobs[0], str(tmp_path / "global"))  # the global registry does not know it
    outcome = run_sweep(jobs, tmp_path / "out", registry=copy)
    assert outcome.finished == 1 and outcome.failed == 0
    (line,) = ResultsFile(tmp_path / "out" / "results.jsonl").load()
    assert line.method == line.action_space == "MYP"
