"""JSON schemas of reply models, in the subset that providers' structured output accepts.

OpenAI's strict ``json_schema`` mode requires every property to be listed in ``required`` and
``additionalProperties: false`` on every object, and rejects some keywords (``default``,
``prefixItems``, string lengths); ``$ref`` with sibling keywords is also rejected by some
OpenAI-compatible servers. :func:`provider_schema` rewrites pydantic's schema accordingly (refs
inlined, tuples as fixed-length arrays); the lost constraints are still checked when the reply
is validated, and the prompt shows the same schema.
"""

from __future__ import annotations

import copy
import functools
import json
from typing import Any

from pydantic import BaseModel

__all__ = ["provider_schema", "reply_format_text"]

_DROP = {"title", "default", "maxLength", "minLength", "examples"}


def provider_schema(model: type[BaseModel]) -> dict[str, Any]:
    """Return the strict-mode-compatible JSON schema of a reply model.

    Args:
        model: A pydantic model class (see :mod:`apvlm.vlm.replies`).

    Returns:
        A self-contained schema (no ``$defs``) with all properties required and no
        additional properties; a new dict at each call (the caller may change it).
    """
    return json.loads(_schema_text(model))


@functools.cache
def _schema_text(model: type[BaseModel]) -> str:
    """:func:`provider_schema` as JSON text, built once per model: every call's request, its reply
    format and its hash take the schema, and pydantic takes a few ms to build it. A reply model
    is a class that does not change (:mod:`apvlm.vlm.replies` builds one per action space)."""
    raw = model.model_json_schema()
    defs = raw.pop("$defs", {})
    return json.dumps(_tighten(raw, defs))


def _tighten(node: Any, defs: dict[str, Any]) -> Any:
    if isinstance(node, list):
        return [_tighten(item, defs) for item in node]
    if not isinstance(node, dict):
        return node
    if "$ref" in node:
        target = copy.deepcopy(defs[node["$ref"].rsplit("/", 1)[-1]])
        merged = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
        return _tighten(merged, defs)
    out = {k: _tighten(v, defs) for k, v in node.items() if k not in _DROP}
    if "prefixItems" in out:
        items = out.pop("prefixItems")
        unique = [json.loads(s) for s in dict.fromkeys(json.dumps(i, sort_keys=True) for i in items)]
        out["items"] = unique[0] if len(unique) == 1 else {"anyOf": unique}
        out["minItems"] = out["maxItems"] = len(items)
    if out.get("type") == "object" or "properties" in out:
        props = out.setdefault("properties", {})
        out["required"] = list(props)
        out["additionalProperties"] = False
    return out


def reply_format_text(model: type[BaseModel]) -> str:
    """Return the reply-format instruction that fills a template's ``$reply_format``."""
    schema = _schema_text(model)
    return (
        "Reply with one JSON object and nothing else (no code fences, no text around it), "
        f"matching this JSON schema:\n{schema}"
    )
