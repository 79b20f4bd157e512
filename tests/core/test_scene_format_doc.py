"""docs/scene-format.md: its example is the packaged file it names, and it documents every field and size."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from apvlm.core.scene import OBJECT_KINDS, SIZE_DEFAULTS, Goal, Jitter, Scene, SceneObject, load_scene, scene_from_dict

DOC = Path(__file__).resolve().parents[2] / "docs" / "scene-format.md"


def _rows(text: str) -> dict[str, str]:
    """The doc's table rows by their first cell's code name (`name` -> the whole row)."""
    rows = {}
    for line in text.splitlines():
        match = re.match(r"\| `([a-z_]+)` \|", line)
        if match:
            rows.setdefault(match.group(1), line)
    return rows


def test_the_example_is_the_packaged_scene():
    text = DOC.read_text()
    example = re.search(r"<!-- scene-format-example.*?```toml\n(.*?)```", text, re.S)
    assert example is not None, "docs/scene-format.md lost its example"
    scene = scene_from_dict(tomllib.loads(example.group(1)), source="docs/scene-format.md")
    assert scene == load_scene(scene.name)


def test_every_field_and_every_kind_with_its_size_defaults_is_documented():
    rows = _rows(DOC.read_text())
    for model in (Scene, SceneObject, Goal, Jitter):
        missing = sorted(set(model.model_fields) - set(rows))
        assert not missing, f"{model.__name__} fields not in docs/scene-format.md: {missing}"
    for field in ("pos_m", "yaw_deg"):
        assert f"| {Jitter.model_fields[field].default} |" in rows[field]
    for kind in OBJECT_KINDS:
        row = rows[kind]
        for key, default in SIZE_DEFAULTS[kind].items():
            assert f"`{key}` {default:g}" in row, (kind, key)


def test_the_catalogue_example_validates_and_takes_the_golf_balls_answers():
    text = DOC.read_text()
    example = re.search(r"A scene of catalogue kinds on a wooden table.*?```toml\n(.*?)```", text, re.S)
    assert example is not None, "docs/scene-format.md lost its catalogue example"
    scene = scene_from_dict(tomllib.loads(example.group(1)), source="docs/scene-format.md")
    assert scene.table == "wood" and scene.accepts("a golf ball") and not scene.accepts("a ping pong ball")


def test_the_count_example_validates_and_counts_the_marbles_only():
    text = DOC.read_text()
    example = re.search(r"A count query: three marbles.*?```toml\n(.*?)```", text, re.S)
    assert example is not None, "docs/scene-format.md lost its count example"
    scene = scene_from_dict(tomllib.loads(example.group(1)), source="docs/scene-format.md")
    assert scene.query_kind == "count" and scene.answers == ("3",) and scene.target_group == ("m1", "m2", "m3")
    assert scene.accepts("There are three marbles.") and not scene.accepts("four")
