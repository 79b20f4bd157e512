"""Marker layouts: TOML and JSON files, the field named in every error, the default layout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apvlm.perception.errors import MarkerLayoutError
from apvlm.perception.marker_layout import default_layout, load_layout


def _layout_doc() -> dict:
    return {
        "dictionary": "DICT_4X4_50",
        "size": 0.05,
        "reference_id": 4,
        "markers": [
            {"id": 4, "pos": [0.0, 0.4, 0.0]},
            {"id": 1, "position": [0.0, 0.1, 0.0], "euler_deg": [0.0, 0.0, 90.0]},
        ],
    }


def test_load_layout_toml_and_json(tmp_path) -> None:
    toml = tmp_path / "table.toml"
    toml.write_text(
        'dictionary = "DICT_4X4_50"\nsize = 0.05\nreference_id = 4\n'
        "[[markers]]\nid = 4\npos = [0.0, 0.4, 0.0]\n"
        "[[markers]]\nid = 1\nposition = [0.0, 0.1, 0.0]\neuler_deg = [0.0, 0.0, 90.0]\n"
    )
    js = tmp_path / "table.json"
    js.write_text(json.dumps(_layout_doc()))
    for path in (toml, js):
        layout = load_layout(path)
        assert [m.id for m in layout.markers] == [1, 4]
        assert layout.reference.id == 4
        np.testing.assert_allclose(layout.reference.position, [0.0, 0.4, 0.0])
        # Yaw 90 deg: the marker's x axis lies along base y.
        np.testing.assert_allclose(layout.by_id(1).T_base_marker[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"dictionary": "DICT_FOO"}, "dictionary"),
        ({"size": -1}, "size"),
        ({"reference_id": 7}, "reference_id"),
        ({"markers": []}, "markers"),
        ({"markers": [{"id": 60, "pos": [0, 0, 0]}]}, "markers[0].id"),
        ({"markers": [{"id": 1, "pos": [0, 0]}]}, "markers[0].pos"),
        ({"markers": [{"id": 1, "pos": [0, 0, 0]}, {"id": 1, "pos": [1, 0, 0]}]}, "markers[1].id"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_layout_names_file_and_field(tmp_path, change: dict, field: str) -> None:
    doc = {**_layout_doc(), **change}
    if "markers" in change and "reference_id" not in change:
        doc["reference_id"] = change["markers"][0]["id"] if change["markers"] else 0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(MarkerLayoutError) as info:
        load_layout(path)
    message = str(info.value)
    assert str(path) in message and f"'{field}'" in message and "\n" not in message


def test_layout_file_errors(tmp_path) -> None:
    with pytest.raises(MarkerLayoutError, match="cannot read"):
        load_layout(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("size = [")
    with pytest.raises(MarkerLayoutError, match="not valid TOML"):
        load_layout(broken)


def test_default_layout_round_trips_through_a_file(tmp_path) -> None:
    layout = default_layout()
    doc = {
        "reference_id": layout.reference_id,
        "markers": [{"id": m.id, "pos": m.position.tolist()} for m in layout.markers],
    }
    path = tmp_path / "default.json"
    path.write_text(json.dumps(doc))
    loaded = load_layout(path)
    for a, b in zip(layout.markers, loaded.markers):
        np.testing.assert_allclose(a.T_base_marker, b.T_base_marker)
