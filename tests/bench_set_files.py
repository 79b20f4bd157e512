"""Small benchmark sets of the tests' own: scene files in a set's folder and its ``MANIFEST.sha256``,
written as a generated set is (:func:`apvlm.core.bench_sets.write_manifest`)."""

from __future__ import annotations

import re
from pathlib import Path

from apvlm.core.bench_sets import write_manifest
from apvlm.core.scene import packaged_scenes

__all__ = ["scene_text", "write_set"]


def scene_text(packaged: str, *, name: str, fields: str = "") -> str:
    """The packaged scene ``packaged``'s file, renamed ``name``, with top-level ``fields`` (TOML lines) added."""
    text = packaged_scenes()[packaged].read_text(encoding="utf-8")
    text = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', text, count=1)
    return fields + text


def write_set(root: Path, scenes: dict[str, str], *, name: str = "apvlm-bench-v1") -> Path:
    """A set called ``name`` under ``root``: scene stem -> file text, and its manifest; returns its folder."""
    folder = root / name
    folder.mkdir(parents=True)
    for stem, text in scenes.items():
        (folder / f"{stem}.toml").write_text(text, encoding="utf-8")
    write_manifest(folder)
    return folder
