"""The provider schema of a reply model is built once and handed out as a fresh copy."""

import json

from apvlm.vlm.replies import policy_reply_model
from apvlm.vlm.schema import provider_schema, reply_format_text


def test_the_schema_is_built_once_per_model_and_each_caller_gets_its_own(monkeypatch):
    model = policy_reply_model(target="point", rotations=("x",), point_bounds=[(0, 3), (0, 3), (1, 2)])
    first = provider_schema(model)
    built = []
    monkeypatch.setattr(model, "model_json_schema", lambda *a, **k: built.append(1) or {})
    first["properties"].clear()  # a caller changing its copy changes no one else's
    again = provider_schema(model)
    assert built == [] and set(again["properties"]) == {"reasoning", "point", "rot_x_deg"}
    assert reply_format_text(model).endswith("\n" + json.dumps(again))
