"""The graders of each query kind, the query kinds' scene rules, and several contents per container."""

from __future__ import annotations

import itertools
import math
import tomllib

import numpy as np
import pytest

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.errors import SceneError
from apvlm.core.grading import (
    Container,
    colour_named,
    count_given,
    grade_colour,
    grade_count,
    grade_which,
    names_answer,
    telling_answers,
)
from apvlm.core.scene import load_scene, packaged_scenes, scene_from_dict
from apvlm.core.scene_rules import CLEARANCE_M, MAX_CONTENTS, envelope, packing


@pytest.mark.parametrize(
    "reply, right",
    [
        ("A white Golf-Ball.", True),
        ("golf ball", True),
        ("I think it is a golf ball, not a ping pong ball", True),
        ("no golf ball", False),
        ("It is not a golf ball", False),
        ("not the golf ball", False),
        ("without any golf ball", False),
        ("a ball", False),
        ("golfing", False),
        ("", False),
    ],
)
def test_identity_takes_an_answers_words_in_a_row_not_negated(reply, right):
    assert names_answer(reply, ("golf ball", "golfball")) is right


def test_identity_negations_no_ball_not_a_key():
    assert names_answer("a ball", ("ball",)) and not names_answer("no ball", ("ball",))
    assert names_answer("It is a key.", ("key",)) and not names_answer("It is not a key.", ("key",))
    assert names_answer("not a coin, a key", ("key",))  # the key is not negated


@pytest.mark.parametrize(
    "reply, number",
    [
        ("3", 3),
        ("three", 3),
        ("There are three marbles in the tin.", 3),
        ("I count 3 marbles", 3),
        ("Four.", 4),
        ("none", 0),
        ("There are no marbles", 0),
        ("zero", 0),
        ("nothing is in it", 0),
        ("not 2 but 3", 3),
        ("No, three.", 3),
        ("not one", None),
        ("No.", None),
        ("a few marbles", None),
        ("", None),
    ],
)
def test_count_reads_the_first_number_the_reply_gives(reply, number):
    assert count_given(reply) == number


@pytest.mark.parametrize(
    "reply, number",
    [
        ("I see one die and three marbles", 3),
        ("1 die 2 marbles", 2),
        ("three red marbles and a die", 3),
        ("two small blue glass marbles, one die", 2),
        ("No die, but three marbles.", 3),
        ("one glass marble", 1),
        ("3 or 4 marbles", 4),  # no number is skipped on the way to the name
        ("There are 3.", 3),  # no name: the first number
    ],
)
def test_count_takes_the_number_before_what_is_counted(reply, number):
    assert count_given(reply, ("marble", "glass marble")) == number


def test_count_names_take_their_plurals():
    assert count_given("one ping pong ball and two golf balls", ("golf ball", "golfball")) == 2
    assert count_given("a die and 2 batteries", ("battery", "aa battery")) == 2
    assert count_given("1 key, 3 strawberries", ("strawberry",)) == 3


def test_count_accepts_only_the_right_number():
    assert grade_count("three marbles", 3) and grade_count("3", 3)
    assert not grade_count("two marbles", 3) and not grade_count("2 or 3", 3) and not grade_count("some", 3)
    assert grade_count("there are none", 0) and grade_count("no marbles", 0)
    assert not grade_count("no marbles", 1) and not grade_count("", 0)


@pytest.mark.parametrize(
    "reply, colour",
    [
        ("red", "red"),
        ("It is a crimson die", "red"),
        ("scarlet", "red"),
        ("gray", "grey"),
        ("a grey coin", "grey"),
        ("golden", "gold"),
        ("Aluminum", "aluminium"),
        ("not blue but red", "red"),
        ("It is not a blue die, it is red", "red"),
        ("no colour I know", None),
        ("", None),
    ],
)
def test_colour_reads_the_first_colour_named_not_negated(reply, colour):
    assert colour_named(reply) == colour


def test_colour_accepts_the_right_colour_with_synonyms():
    assert grade_colour("It looks gray", ("grey",)) and grade_colour("grey", ("gray",))
    assert grade_colour("a golden coin", ("gold",)) and grade_colour("Crimson.", ("red",))
    assert grade_colour("not blue but red", ("red",))
    assert not grade_colour("red, or maybe blue", ("blue",))  # the first colour named counts
    assert not grade_colour("not red", ("red",)) and not grade_colour("a coin", ("gold",))


RED_CUP = Container("cup_a", ("plastic cup", "cup", "party cup"), "red")
BLUE_CUP = Container("cup_b", ("plastic cup", "cup", "party cup"), "blue")
RED_MUG = Container("mug", ("mug", "coffee mug"), "red")
TIN = Container("tin", ("tin", "tin can", "can"), "aluminium")


@pytest.mark.parametrize(
    "reply, right",
    [
        ("the red cup", True),
        ("The red plastic cup.", True),
        ("red", True),
        ("the red one, not the blue one", True),
        ("it is in the red cup, not the blue cup", True),
        ("cup_a", True),
        ("the blue cup", False),
        ("the cup", False),  # tells nothing apart
        ("the red cup or the blue cup", False),  # names the other too
        ("not the red cup", False),
        ("", False),
    ],
)
def test_which_names_the_holder_by_what_tells_it_apart_and_no_other(reply, right):
    assert grade_which(reply, RED_CUP, [BLUE_CUP]) is right


def test_which_tells_containers_apart_by_kind_or_by_colour_and_kind():
    assert grade_which("the mug", RED_MUG, [RED_CUP])  # the other is another kind
    assert not grade_which("the red one", RED_MUG, [RED_CUP])  # both are red
    assert grade_which("the mug, not the cup", RED_MUG, [RED_CUP])
    assert grade_which("I can see it in the red cup", RED_CUP, [BLUE_CUP, TIN])  # "can" alone names no tin
    assert not grade_which("the red cup next to the tin can", RED_CUP, [BLUE_CUP, TIN])
    assert telling_answers(RED_MUG, [RED_CUP]) == ["mug", "coffee mug"]
    assert telling_answers(RED_CUP, [BLUE_CUP]) == ["red plastic cup", "red cup", "red party cup"]
    assert telling_answers(RED_CUP, [Container("c", RED_CUP.kinds, "red")]) == []


MUG_OF = """
name = "t"
query = "{query}"
query_kind = "{kind}"
[[objects]]
name = "mug"
kind = "coffee_mug"
colour = "red"
pos = [0.1, 0.5, 0.0]
[[objects]]
name = "cup"
kind = "plastic_cup"
colour = "blue"
pos = [-0.15, 0.5, 0.0]
"""


def _scene(kind: str, query: str, contents: str, **top) -> str:
    head = "".join(f"{k} = {v}\n" for k, v in top.items())
    return head + MUG_OF.format(kind=kind, query=query) + contents


def _content(name: str, kind: str, inside: str = "mug", *, target: bool = False, extra: str = "") -> str:
    return f'[[objects]]\nname = "{name}"\nkind = "{kind}"\ninside = "{inside}"\n{extra}' + (
        "target = true\n" if target else ""
    )


THREE_MARBLES = (
    _content("m1", "marble", target=True)
    + _content("m2", "marble", extra='colour = "red"\n')
    + _content("m3", "marble")
    + _content("d", "die")  # not a marble: not counted
    + _content("m4", "marble", "cup")  # in the other container: not counted
)

SCENES = {
    "identity": (_scene("identity", "What is inside the mug?", _content("b", "golf_ball", target=True)), "golf ball"),
    "count": (_scene("count", "How many marbles are in the mug?", THREE_MARBLES), "3"),
    "colour": (
        _scene(
            "colour",
            "What colour is the object in the mug?",
            _content("c", "coin", target=True, extra='colour = "copper"\n'),
        ),
        "copper",
    ),
    "which": (
        _scene("which", "Which container holds the key?", _content("k", "key", "cup", target=True)),
        "plastic cup",
    ),
}


@pytest.mark.parametrize("kind", list(SCENES))
def test_each_kind_takes_its_default_answers_and_the_oracles_answer_is_accepted(kind):
    text, first = SCENES[kind]
    scene = scene_from_dict(tomllib.loads(text))
    assert scene.query_kind == kind and scene.answers[0] == first
    assert scene.accepts(scene.answers[0]), "the oracle analyzer answers answers[0]: its grader must accept it"


def test_the_packaged_scenes_are_identity_queries_whose_first_answer_is_accepted():
    for name in packaged_scenes():
        scene = load_scene(name)
        assert scene.query_kind == "identity" and scene.accepts(scene.answers[0])
        assert scene.target_group == (scene.target.name,) and scene.tier is None and scene.difficulty == {}


def test_a_count_query_counts_the_targets_kind_in_its_container():
    scene = scene_from_dict(tomllib.loads(SCENES["count"][0]))
    assert scene.target_group == ("m1", "m2", "m3")
    assert scene.accepts("There are three marbles.") and not scene.accepts("four") and not scene.accepts("5")
    assert scene.accepts("one die and three marbles") and not scene.accepts("three dice and one marble")
    # every query kind but count is about the target alone
    for kind, query in (("identity", "What is in the mug?"), ("colour", "What colour?"), ("which", "Which one?")):
        text = SCENES["count"][0].replace('"count"', f'"{kind}"').replace("How many marbles are in the mug?", query)
        assert scene_from_dict(tomllib.loads(text)).target_group == ("m1",)


def test_the_colour_and_which_graders_read_the_scene():
    colour = scene_from_dict(tomllib.loads(SCENES["colour"][0]))
    assert colour.accepts("It is a copper coin") and not colour.accepts("gold") and not colour.accepts("coin")
    assert colour.answers == ("copper", "brown", "orange")  # a metal's colour, and what else a person calls it
    silver = scene_from_dict(tomllib.loads(SCENES["colour"][0].replace('colour = "copper"', 'colour = "silver"')))
    assert silver.accepts("a grey coin") and silver.accepts("Silver.") and not silver.accepts("gold")
    which = scene_from_dict(tomllib.loads(SCENES["which"][0]))
    assert which.answers == ("plastic cup", "cup", "party cup")
    assert which.accepts("the blue cup") and which.accepts("the cup, not the mug") and not which.accepts("the mug")
    assert not which.accepts("the red one")  # the mug is red


def test_tier_and_difficulty_are_read():
    text, _ = SCENES["identity"]
    scene = scene_from_dict(tomllib.loads('tier = "hard"\ndifficulty = { panda = 2, ur5e = 0 }\n' + text))
    assert scene.tier == "hard" and scene.difficulty == {"panda": 2, "ur5e": 0}


ON_TABLE = '[[objects]]\nname = "{name}"\nkind = "{kind}"\npos = [0.3, 0.3, 0.0]\ntarget = true\n'


@pytest.mark.parametrize(
    "text, message",
    [
        # count
        (
            'answers = ["4"]\n' + SCENES["count"][0],
            "answers[0]: '4' does not give 3, the number of marble objects inside 'mug'",
        ),
        ('answers = ["3", "some"]\n' + SCENES["count"][0], "answers[1]: 'some' does not give 3"),
        (
            _scene(
                "count",
                "How many marbles are there?",
                ON_TABLE.format(name="m", kind="marble"),
            ),
            "query_kind: a count query's target must be inside a container; 'm' is in none",
        ),
        # colour
        (
            _scene("colour", "What colour is it?", _content("b", "ball", target=True)),
            "answers: missing; a colour query's target of a geometric kind, or with rgba, must list the colours",
        ),
        (
            'answers = ["shiny"]\n' + _scene("colour", "What colour is it?", _content("b", "ball", target=True)),
            "answers[0]: 'shiny' names no colour",
        ),
        # which
        (
            'answers = ["red mug"]\n' + SCENES["which"][0],
            "answers[0]: 'red mug' does not tell 'cup' apart from the other containers",
        ),
        (
            SCENES["which"][0].replace('kind = "plastic_cup"\ncolour = "blue"', 'kind = "coffee_mug"\ncolour = "red"'),
            "query_kind: 'cup' holds the target but is called what another container is, by kind and colour",
        ),
        (
            _scene(
                "which",
                "Which one holds the key?",
                ON_TABLE.format(name="k", kind="key"),
            ),
            "query_kind: a which query's target must be inside a container; 'k' is in none",
        ),
        # several contents: at most MAX_CONTENTS, and they must fit side by side
        (
            _scene(
                "count",
                "How many marbles are in the mug?",
                "".join(_content(f"m{i}", "marble", target=i == 0) for i in range(5)),
            ),
            f"objects[6].inside: 'mug' already holds {MAX_CONTENTS} objects, the most a container holds",
        ),
        (
            _scene(
                "identity", "What is in the mug?", _content("a", "golf_ball", target=True) + _content("b", "golf_ball")
            ),
            "objects[3].inside: the 2 objects inside 'mug', packed on its floor, reach 0.0434 m from its axis (room for 0.0345 m",
        ),
        # the new fields
        ('tier = "extreme"\n' + SCENES["identity"][0], "tier: Input should be 'easy', 'medium' or 'hard'"),
        (
            "difficulty = { panda = -1 }\n" + SCENES["identity"][0],
            "difficulty.panda: Input should be greater than or equal to 0",
        ),
        (
            'query_kind = "why"\n' + SCENES["identity"][0].replace('query_kind = "identity"\n', ""),
            "query_kind: Input should be",
        ),
    ],
)
def test_scenes_that_do_not_fit_their_query_kind_are_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"scene {path}: {message}"), str(info.value)
    assert "\n" not in str(info.value)


def test_four_contents_fit_in_a_mug_and_a_tilted_one():
    contents = "".join(_content(f"m{i}", "marble", target=i == 0) for i in range(3)) + _content("d", "die")
    for tilt in ("", "euler_deg = [40.0, 0.0, 0.0]\n"):
        text = _scene("count", "How many marbles are in the mug?", contents).replace(
            'colour = "red"\n', 'colour = "red"\n' + tilt, 1
        )
        scene = scene_from_dict(tomllib.loads(text))
        assert len(scene.target_group) == 3 and scene.answers == ("3",)


def _keeps_the_clearance(contents, offsets, reach):
    """Whether packed contents keep CLEARANCE_M apart and lie within ``reach``: as discs of their
    radius round a ring, or as their outlines' boxes in a row (offsets on the y axis)."""
    lo = np.array([env.outline.min(axis=0) for env in contents]) + offsets
    hi = np.array([env.outline.max(axis=0) for env in contents]) + offsets
    if np.allclose(offsets[:, 0], 0.0):  # a row: boxes along y
        order = np.argsort(offsets[:, 1])
        gaps = lo[order[1:], 1] - hi[order[:-1], 1]
        far = np.maximum(np.abs(lo), np.abs(hi))
        return bool(np.all(gaps >= CLEARANCE_M - 1e-12) and np.hypot(far[:, 0], far[:, 1]).max() <= reach + 1e-12)
    radii = [env.radius for env in contents]
    apart = all(
        math.dist(a, b) >= radii[i] + radii[j] + CLEARANCE_M - 1e-12
        for (i, a), (j, b) in itertools.combinations(enumerate(offsets), 2)
    )
    return apart and all(math.hypot(*o) + r <= reach + 1e-12 for o, r in zip(offsets, radii, strict=True))


def test_round_contents_pack_in_a_ring_and_lying_ones_in_a_row_with_the_clearance_between_them():
    marble, die, battery, key = (envelope(k, CATALOGUE[k].size) for k in ("marble", "die", "aa_battery", "key"))
    offsets, reach = packing([marble])
    assert reach == marble.radius and not offsets.any()  # one content stands on the centre, as it always did
    for contents in ([marble] * 4, [marble, marble, die], [die, marble], [battery] * 3, [key, battery], [die] * 4):
        offsets, reach = packing(contents)
        assert offsets.shape == (len(contents), 2) and _keeps_the_clearance(contents, offsets, reach), contents
    ring, _ = packing([marble] * 4)
    assert not np.allclose(ring[:, 0], 0.0)  # round ones round a ring
    offsets, reach = packing([battery] * 3)  # lying ones side by side, their long sides together
    half_x, half_y = battery.outline.max(axis=0)
    assert np.allclose(offsets[:, 0], 0.0) and np.allclose(np.diff(offsets[:, 1]), 2 * half_y + CLEARANCE_M)
    assert reach == pytest.approx(math.hypot(half_x, 3 * half_y + CLEARANCE_M))


@pytest.mark.parametrize(
    "kind, most",
    [("marble", 4), ("die", 4), ("coin", 4), ("screw", 4), ("lego_brick", 3), ("aa_battery", 3), ("eraser", 2)]
    + [("walnut", 2), ("golf_ball", 1), ("key", 1)],
)
def test_a_mug_holds_as_many_of_a_kind_as_the_docs_say(kind, most):
    def holds(n: int) -> bool:
        contents = "".join(_content(f"c{i}", kind, target=i == 0) for i in range(n))
        try:
            scene_from_dict(tomllib.loads(_scene("count", "How many are in the mug?", contents)))
        except SceneError:
            return False
        return True

    assert holds(most) and (most == MAX_CONTENTS or not holds(most + 1))
