"""The TOML writer: what tomllib reads back is the table written, and the same table gives the same bytes."""

from __future__ import annotations

import math
import tomllib

import pytest

from apvlm.core.scene import packaged_scenes, scene_from_dict
from apvlm.core.toml_writer import toml_text


def _lists(value):
    """``value`` with tuples as lists, as tomllib gives them back."""
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_lists(v) for v in value]
    return value


def test_a_scene_table_reads_back_as_written():
    table = {
        "name": 'quote " and backslash \\ and tab \t and newline \n and bell \x07 and é ✓',
        "count": -3,
        "ratio": 1e-05,
        "big": 1.5e20,
        "negative_zero": -0.0,
        "flag": False,
        "empty": [],
        "nested": [[1, 2], [3.25, "x"]],
        "odd key": "needs quotes",
        "difficulty": {"panda": 2, "ur5e": 0},
        "objects": [
            {"name": "mug", "pos": (0.12, 0.48, 0.0), "size": {"radius": 0.041, "height": 0.095}, "target": True},
            {"name": "ball", "inside": "mug", "size": {}},
        ],
        "jitter": {"pos_m": 0.0, "yaw_deg": 0.0},
    }
    text = toml_text(table, comments=["made by a test", ""])
    back = tomllib.loads(text)
    assert back == _lists(table)
    assert math.copysign(1.0, back["negative_zero"]) == -1.0
    assert text.startswith("# made by a test\n#\n\n")
    assert toml_text(dict(table), comments=["made by a test", ""]) == text  # the same table, the same bytes


def test_the_layout_is_plain_values_then_sections_in_the_tables_order():
    table = {
        "name": "s",
        "difficulty": {"panda": 1},
        "query": "What is inside the mug?",
        "objects": [{"name": "mug", "size": {"radius": 0.04}}, {"name": "ball"}],
        "jitter": {"pos_m": 0.0},
    }
    assert toml_text(table) == (
        'name = "s"\n'
        'query = "What is inside the mug?"\n'
        "\n[difficulty]\npanda = 1\n"
        '\n[[objects]]\nname = "mug"\nsize = { radius = 0.04 }\n'
        '\n[[objects]]\nname = "ball"\n'
        "\n[jitter]\npos_m = 0.0\n"
    )


@pytest.mark.parametrize("name", sorted(packaged_scenes()))
def test_every_packaged_scene_reads_back_as_the_same_scene(name):
    data = tomllib.loads(packaged_scenes()[name].read_text(encoding="utf-8"))
    again = tomllib.loads(toml_text(data))
    assert again == data
    assert scene_from_dict(again) == scene_from_dict(data)


def test_what_toml_cannot_hold_here_is_refused():
    with pytest.raises(ValueError, match="finite"):
        toml_text({"x": float("nan")})
    with pytest.raises(ValueError, match="finite"):
        toml_text({"pos": [0.0, float("inf")]})
    with pytest.raises(TypeError, match="cannot write a set"):
        toml_text({"x": {1, 2}})
    with pytest.raises(TypeError, match="keys are strings"):
        toml_text({"x": {1: 2}})
    with pytest.raises(ValueError, match="one line"):
        toml_text({"x": 1}, comments=["two\nlines"])
