"""Benchmark sets: frozen folders of scene files, whose scenes are named ``SET/SCENE``.

A set is a folder of the packaged ``apvlm/benchsets`` (``apvlm-bench-v1``) holding scene files
and ``MANIFEST.sha256``: one line per scene file, ``<sha256 in hex>  <file name>``, as
``sha256sum`` writes it (``sha256sum --check MANIFEST.sha256`` checks a set by hand). Its scenes
are the files its manifest lists, in the manifest's order, each named by its set and its stem
(``apvlm-bench-v1/easy-01``): :func:`apvlm.core.scene.load_scene` and the sweep's job keys
resolve such names here.

A frozen benchmark is its files as they were checked when the set was generated, so a scene
whose file's digest differs from its manifest line is refused, with one line naming the file;
so are a listed file that is missing and, when a whole set is listed, a scene file the manifest
does not list.

Every function takes the folder the sets live in as ``root``, the packaged one by default
(:func:`packaged_root`), so that a test can build a set of its own.
"""

from __future__ import annotations

import hashlib
import re
from importlib import resources
from pathlib import Path

from apvlm.core.errors import SceneError
from apvlm.core.files import write_atomic

__all__ = ["MANIFEST", "bench_scene_file", "bench_sets", "packaged_root", "set_scenes", "write_manifest"]

MANIFEST = "MANIFEST.sha256"
"""The file of a set's folder listing its scene files and their sha256 digests."""

_LINE = re.compile(r"([0-9a-f]{64}) [ *](\S+\.toml)")  # sha256sum's text and binary modes


def packaged_root() -> Path:
    """The folder of the packaged benchmark sets (``apvlm/benchsets``)."""
    return Path(str(resources.files("apvlm") / "benchsets"))


def bench_sets(root: Path | None = None) -> dict[str, Path]:
    """Set names -> their folders: the folders of ``root`` (default: the packaged sets) that hold a manifest."""
    root = packaged_root() if root is None else root
    if not root.is_dir():
        return {}
    return {p.name: p for p in sorted(root.iterdir()) if (p / MANIFEST).is_file()}


def _manifest(name: str, folder: Path) -> dict[str, str]:
    """File name -> sha256 hex of the set ``name`` in ``folder``.

    Raises:
        SceneError: The manifest cannot be read, or a line of it is not ``<64 hex digits>  <name>.toml``.
    """
    path = folder / MANIFEST
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"benchmark set {name}: cannot read {MANIFEST}: {error}") from None
    digests: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        match = _LINE.fullmatch(line)
        if match is None or "/" in match[2]:
            raise SceneError(
                f"benchmark set {name}: {MANIFEST} line {number} is not '<sha256 hex>  <file>.toml': {line[:80]!r}"
            )
        digests[match[2]] = match[1]
    return digests


def _checked(name: str, folder: Path, file: str, digest: str) -> Path:
    """The path of the set's scene ``file`` once its content has the manifest's ``digest``."""
    path = folder / file
    try:
        actual = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as error:
        raise SceneError(
            f"benchmark set {name}: {file} is in {MANIFEST} but cannot be read: {error.strerror}"
        ) from None
    if actual != digest:
        raise SceneError(
            f"benchmark set {name}: {file} differs from its digest in {MANIFEST} (sha256 {actual[:12]}..., "
            f"listed {digest[:12]}...): a frozen set's scenes are the files as they were checked; "
            "restore the file, or regenerate the set and its manifest"
        )
    return path


def _folder(name: str, root: Path | None) -> Path:
    sets = bench_sets(root)
    if name not in sets:
        raise SceneError(f"no benchmark set {name!r}; the sets are {sorted(sets) or 'none'}")
    return sets[name]


def set_scenes(name: str, *, root: Path | None = None) -> dict[str, Path]:
    """The scenes of the set ``name``: ``SET/SCENE`` -> file, in the manifest's order, every file checked.

    Raises:
        SceneError: One line: no such set, a bad manifest, a listed file missing or differing
            from its digest, or a scene file in the set's folder that the manifest does not list.
    """
    folder = _folder(name, root)
    digests = _manifest(name, folder)
    unlisted = sorted(p.name for p in folder.glob("*.toml") if p.name not in digests)
    if unlisted:
        raise SceneError(
            f"benchmark set {name}: {unlisted[0]} is not in {MANIFEST} (a set's scenes are the files it lists)"
        )
    return {f"{name}/{Path(file).stem}": _checked(name, folder, file, digest) for file, digest in digests.items()}


def bench_scene_file(scene: str, *, root: Path | None = None) -> Path | None:
    """The file of the benchmark scene named ``scene`` (``SET/SCENE``), its digest checked; None
    when ``scene`` is no such name (not ``SET/SCENE``, or no set is called ``SET``).

    Raises:
        SceneError: One line: the set has no such scene, its manifest is bad, or the file is
            missing or differs from its digest.
    """
    set_name, slash, stem = scene.partition("/")
    if not slash or not stem or "/" in stem or stem.endswith(".toml"):
        return None
    folder = bench_sets(root).get(set_name)
    if folder is None:
        return None
    digests = _manifest(set_name, folder)
    file = f"{stem}.toml"
    if file not in digests:
        stems = [Path(f).stem for f in digests]
        listed = f"{stems[0]} ... {stems[-1]}, {len(stems)} scenes" if stems else "none"
        raise SceneError(f"benchmark set {set_name} has no scene {stem!r} (its scenes: {listed})")
    return _checked(set_name, folder, file, digests[file])


def write_manifest(folder: Path) -> Path:
    """Write ``folder``'s :data:`MANIFEST`: a ``<sha256>  <file>`` line (``sha256sum``'s format)
    for each ``*.toml`` file in it, sorted by name; returns its path."""
    lines = [
        f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}\n"
        for p in sorted(folder.glob("*.toml"), key=lambda p: p.name)
    ]
    path = folder / MANIFEST
    write_atomic(path, "".join(lines).encode("utf-8"))
    return path
