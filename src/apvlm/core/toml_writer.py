"""A byte-stable TOML writer for scene files: the same table, the same bytes, on any machine.

Python reads TOML (tomllib) but writes none, and the generated benchmark sets
(:mod:`apvlm.app.scene_generator`) are compared by their sha256 digests, so this writer is
deterministic to the byte: keys in the order the table gives them, floats in Python's
shortest round-trip form (``repr``), strings as TOML basic strings with only the escapes the
TOML spec requires, ``\\n`` line ends. Layout: the top level's plain values first, then each
top-level table as a ``[section]`` and each list of tables as ``[[section]]`` blocks, in the
table's order; tables inside those are written inline (``size = { x = 0.08, y = 0.05 }``).
``tomllib.loads`` of the text gives the table back (tuples come back as lists).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["toml_text"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def toml_text(table: Mapping[str, Any], *, comments: Iterable[str] = ()) -> str:
    """``table`` as TOML text (see the module docs), after a ``# `` line for each of ``comments``.

    Values may be strings, bools, ints, finite floats, lists or tuples of values, and tables
    (mappings with string keys).

    Raises:
        ValueError: A float that is not finite (TOML's ``nan`` and ``inf`` read back, but no
            scene field takes them), or a comment holding a line break.
        TypeError: A value of another type.
    """
    lines = []
    for comment in comments:
        if "\n" in comment or "\r" in comment:
            raise ValueError(f"a comment is one line, got {comment!r}")
        lines.append(f"# {comment}".rstrip())
    if lines:
        lines.append("")
    sections: list[str] = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            sections += ["", f"[{_key(key)}]", *_pairs(value)]
        elif _is_table_list(value):
            for item in value:
                sections += ["", f"[[{_key(key)}]]", *_pairs(item)]
        else:
            lines.append(f"{_key(key)} = {_value(value)}")
    if sections and not lines:
        sections = sections[1:]
    return "\n".join(lines + sections) + "\n"


def _is_table_list(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, Mapping) for v in value)


def _pairs(table: Mapping[str, Any]) -> list[str]:
    return [f"{_key(k)} = {_value(v)}" for k, v in table.items()]


def _key(key: Any) -> str:
    if not isinstance(key, str):
        raise TypeError(f"TOML keys are strings, got {type(key).__name__} {key!r}")
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):  # before int: a bool is an int
        return "true" if value else "false"
    if isinstance(value, int):
        return str(int(value))
    if isinstance(value, float):
        number = float(value)  # a numpy float's repr names its type
        if not math.isfinite(number):
            raise ValueError(f"no scene field takes {number!r}; TOML values here are finite")
        return repr(number)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(_pairs(value)) + " }" if value else "{}"
    if isinstance(value, Sequence):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write a {type(value).__name__} as TOML: {value!r}")


def _string(text: str) -> str:
    out = []
    for char in text:
        if char in _ESCAPES:
            out.append(_ESCAPES[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04X}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'
