"""The catalogue: enough kinds, real sizes, answers a person would give, and contents that fit their containers."""

from __future__ import annotations

import itertools

import pytest

from apvlm.core.catalogue import CATALOGUE, LOOK_ALIKES
from apvlm.core.errors import SceneError
from apvlm.core.scene import CONTAINER_KINDS, GEOMETRIC_KINDS, SIZE_DEFAULTS, scene_from_dict
from apvlm.core.scene_rules import SIZE_RANGE_M, envelope

CONTENTS = [k for k in CATALOGUE.values() if k.role == "content"]
CONTAINERS = [k for k in CATALOGUE.values() if k.role == "container"]


def _scene(content: str, container: str, **extra) -> dict:
    return {
        "name": f"{content}_in_{container}",
        "query": "What is inside the container?",
        "objects": [
            {"name": "container", "kind": container, "pos": [0.1, 0.45, 0.0]},
            {"name": "thing", "kind": content, "inside": "container", "target": True, **extra},
        ],
    }


def test_the_catalogue_has_twelve_contents_and_six_containers_of_real_size():
    assert len(CONTENTS) >= 12 and len(CONTAINERS) >= 6
    assert not set(CATALOGUE) & set(GEOMETRIC_KINDS)
    assert {k.name for k in CONTAINERS} <= set(CONTAINER_KINDS)
    for kind in CATALOGUE.values():
        assert kind.answers and kind.colours, kind.name
        assert kind.form in (*GEOMETRIC_KINDS, "crate")
        lo, hi = SIZE_RANGE_M
        assert all(lo <= v <= hi for v in kind.size.values())
        mine, form = envelope(kind.name, kind.size), envelope(kind.form, kind.size)
        assert (mine.radius, mine.height, mine.top) == (form.radius, form.height, form.top)
        assert SIZE_DEFAULTS[kind.name] == kind.size
    assert abs(2 * CATALOGUE["golf_ball"].size["radius"] - 0.04267) < 1e-4  # the rules' minimum diameter


@pytest.mark.parametrize("content", CONTENTS, ids=lambda k: k.name)
def test_each_content_fits_each_container_it_is_meant_for(content):
    assert content.fits
    for container in content.fits:
        assert CATALOGUE[container].role == "container"
        scene = scene_from_dict(_scene(content.name, container))
        assert scene.target.kind == content.name


def test_a_content_too_big_for_a_container_is_refused():
    with pytest.raises(SceneError, match=r"objects\[1\]\.size: the key .* does not fit in 'container'"):
        scene_from_dict(_scene("key", "cereal_bowl"))


def test_a_catalogue_target_brings_its_answers_and_they_refuse_its_look_alikes():
    golf = scene_from_dict(_scene("golf_ball", "coffee_mug"))
    assert golf.answers == CATALOGUE["golf_ball"].answers
    assert golf.accepts("It is a white golf ball.") and not golf.accepts("a white ball")
    assert not golf.accepts("not a golf ball") and not golf.accepts("a ping pong ball")
    for a, b in itertools.permutations(CONTENTS, 2):  # no content's answers take another's name
        scene = scene_from_dict(_scene(a.name, "lidded_box"))
        assert not scene.accepts(b.answers[0]), (a.name, b.answers[0])
    given = scene_from_dict({**_scene("golf_ball", "coffee_mug"), "answers": ["ball"]})
    assert given.answers == ("ball",)


def test_colour_names_one_of_the_kinds_colours():
    scene = scene_from_dict(_scene("lego_brick", "coffee_mug", colour="blue"))
    assert scene.target.base_rgba() == CATALOGUE["lego_brick"].colour("blue").rgba
    assert scene_from_dict(_scene("die", "coffee_mug")).target.base_rgba() == CATALOGUE["die"].colours[0].rgba
    with pytest.raises(SceneError, match=r"objects\[1\]: .*a lego_brick comes in \['red', .*not 'purple'"):
        scene_from_dict(_scene("lego_brick", "coffee_mug", colour="purple"))
    with pytest.raises(SceneError, match="colour: give colour or rgba, not both"):
        scene_from_dict(_scene("lego_brick", "coffee_mug", colour="red", rgba=[1, 0, 0, 1]))
    geometric = _scene("ball", "mug", colour="white")
    geometric["answers"] = ["ball"]
    with pytest.raises(SceneError, match="colour: a ball has no named colours"):
        scene_from_dict(geometric)


def test_an_unknown_kind_names_both_lists_and_a_geometric_target_still_needs_answers():
    with pytest.raises(SceneError, match=r"objects\[1\]\.kind: unknown kind 'golfball'; the geometric kinds are"):
        scene_from_dict(_scene("golfball", "coffee_mug"))
    with pytest.raises(SceneError, match="answers: missing"):
        scene_from_dict(_scene("ball", "mug"))


def test_a_query_naming_a_catalogue_container_as_a_person_would_must_hold_the_target():
    data = _scene("walnut", "glass_jar")
    data["objects"].append({"name": "other", "kind": "coffee_mug", "pos": [-0.2, 0.45, 0.0]})
    scene_from_dict({**data, "query": "What is in the jar?"})
    with pytest.raises(SceneError, match=r"the query asks about 'other', but the target 'thing' is inside 'container'"):
        scene_from_dict({**data, "query": "What is in the coffee mug?"})


def test_look_alikes_are_contents_taken_for_each_other_both_ways_whose_answers_tell_them_apart():
    assert "ping_pong_ball" in LOOK_ALIKES["golf_ball"] and "eraser" in LOOK_ALIKES["die"]
    for kind, alikes in LOOK_ALIKES.items():
        assert CATALOGUE[kind].role == "content" and alikes and kind not in alikes, kind
        for other in alikes:
            assert kind in LOOK_ALIKES[other], (kind, other)
            scene = scene_from_dict(_scene(kind, "lidded_box"))
            assert not any(scene.accepts(a) for a in CATALOGUE[other].answers), (kind, other)
