"""The oracle analyzer answers the scene's first accepted answer, which the scene's grader accepts, for every query kind."""

from __future__ import annotations

import tomllib
from types import SimpleNamespace

import pytest

from apvlm.core.scene import scene_from_dict
from apvlm.methods.ground_truth import OracleAnalyzer

CONTAINERS = """
name = "t"
query = "{query}"
query_kind = "{kind}"
[[objects]]
name = "mug"
kind = "coffee_mug"
pos = [0.1, 0.5, 0.0]
[[objects]]
name = "tin"
kind = "tin_can"
pos = [-0.15, 0.5, 0.0]
"""


def _in_mug(name: str, kind: str, target: bool = False) -> str:
    return f'[[objects]]\nname = "{name}"\nkind = "{kind}"\ninside = "mug"\ntarget = {str(target).lower()}\n'


QUERIES = {
    "identity": ("What is inside the mug?", _in_mug("b", "golf_ball", True)),
    "count": ("How many dice are in the mug?", _in_mug("d1", "die", True) + _in_mug("d2", "die")),
    "colour": ("What colour is the object in the mug?", _in_mug("c", "coin", True)),
    "which": ("Which one holds the key?", _in_mug("k", "key", True)),
}


@pytest.mark.parametrize("kind", list(QUERIES))
def test_the_oracle_answers_when_the_target_is_identifiable_and_its_grader_accepts_the_answer(kind):
    query, contents = QUERIES[kind]
    scene = scene_from_dict(tomllib.loads(CONTAINERS.format(query=query, kind=kind) + contents))
    truth = SimpleNamespace(scene=scene, answerable_pixels=1536, target_pixels=lambda: 1536)
    answerable, answer, confidence, _ = OracleAnalyzer(truth).analyze()
    assert answerable and confidence == 1.0 and answer == scene.answers[0]
    assert scene.accepts(answer)
    truth.target_pixels = lambda: 1535
    assert OracleAnalyzer(truth).analyze()[:2] == (False, "")
