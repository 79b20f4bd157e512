"""Compiled models kept on disk, so that a process's first world of a kind loads its model
instead of compiling it.

Compiling a world's model (:func:`~apvlm.world.sim.builder.build_model`) takes 2-3 s on a
2-core machine, most of it the robot's meshes (67 of them on the Panda) and, once per process,
simplifying its far links' (:mod:`~apvlm.world.sim.link_meshes`), and frees about 70 MiB of
scratch; loading the same model from MuJoCo's binary format (MJB) takes
0.15-0.25 s. A model is saved under a key naming everything it is compiled from but the trial's
jitter (:func:`cache_key`); a world that loads it moves the objects to its own placement
(:func:`~apvlm.world.sim.builder.place_objects`, as the in-process pool does), and its model is
then, array for array, what a fresh compile gives.

The folder is ``$APVLM_MODEL_CACHE``, or ``apvlm/models`` in ``$XDG_CACHE_HOME`` (default
``~/.cache``); ``APVLM_MODEL_CACHE=off`` turns the cache off. A file is written to a temporary
name and renamed (:func:`~apvlm.core.files.write_atomic`), so a reader never sees half of one; a file that does not load (cut short,
corrupt, of another MuJoCo) is compiled again and replaced, and a folder that cannot be written
leaves the world compiled, not failed. The folder is kept under :data:`MAX_BYTES`: after each
write the files used least recently (by modification time, which a load renews) go.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import os
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

from apvlm.core.files import write_atomic
from apvlm.perception.marker_layout import MarkerLayout
from apvlm.world.sim.builder import (
    BuiltModel,
    build_model,
    index_model,
    place_objects,
    robot_spec_file,
    user_statistics,
)
from apvlm.world.sim.placement import Placement
from apvlm.world.sim.robots import CameraConfig, RobotSpec

__all__ = ["CACHE_ENV", "MAX_BYTES", "cache_folder", "cache_key", "cached_model"]

CACHE_ENV = "APVLM_MODEL_CACHE"
"""The environment variable naming the cache folder, or ``off``."""

MAX_BYTES = 1 << 30
"""The folder's bound [bytes]: a Panda model is about 35 MB, a UR5e's about 10 MB."""

_SUFFIX = ".mjb"
_CODE = ("world/sim", "perception", "core")
"""The folders of apvlm's code that a model is compiled by (builder, robots, placement, markers,
geometry), relative to the package."""


def cache_folder(env: Mapping[str, str] = os.environ) -> Path | None:
    """Where compiled models are kept (see the module docs); None when the cache is off."""
    value = env.get(CACHE_ENV, "").strip()
    if value.lower() == "off":
        return None
    if value:
        return Path(value).expanduser()
    base = env.get("XDG_CACHE_HOME", "").strip()
    return (Path(base) if base else Path.home() / ".cache") / "apvlm" / "models"


def _stamp(path: Path) -> str:
    """A file's path, size and modification time (its name alone when it does not exist)."""
    try:
        stat = path.stat()
    except OSError:
        return f"{path}|missing"
    return f"{path.resolve()}|{stat.st_size}|{stat.st_mtime_ns}"


@functools.cache
def _code_stamp() -> str:
    """The stamps of apvlm's source files that compile a model: an edited tree compiles anew."""
    package = Path(__file__).resolve().parents[2]
    files = sorted(f for folder in _CODE for f in (package / folder).rglob("*.py"))
    return hashlib.sha256("\n".join(_stamp(f) for f in files).encode()).hexdigest()


def _asset_files(spec: mujoco.MjSpec, robot_mjcf: Path) -> list[Path]:
    """The files the robot's model is read from: its MJCF, the XML files beside it (includes)
    and the meshes, textures, height fields and skins it names."""
    folder = Path(robot_mjcf).parent
    files = [Path(robot_mjcf), *sorted(folder.glob("*.xml"))]
    for items, subfolder in (
        (spec.meshes, spec.meshdir),
        (spec.hfields, spec.meshdir),
        (spec.skins, spec.meshdir),
        (spec.textures, spec.texturedir),
    ):
        for item in items:
            if item.file:
                files.append(folder / subfolder / item.file)
    return files


def cache_key(kind: str, spec: mujoco.MjSpec, robot_mjcf: Path) -> str:
    """The file name of a model: its kind (:func:`~apvlm.world.sim.pool.model_kind`: scene,
    robot, MJCF, camera, markers), the versions of MuJoCo and of the mesh simplifier
    (:mod:`~apvlm.world.sim.link_meshes`), apvlm's model-building code and the files
    the robot's model is read from (path, size, modification time each)."""
    h = hashlib.sha256()
    versions = (mujoco.__version__, importlib.metadata.version("fast-simplification"), _code_stamp())
    for part in (kind, *versions, *(_stamp(f) for f in _asset_files(spec, robot_mjcf))):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:32]


def cached_model(
    robot_mjcf: Path,
    robot: RobotSpec,
    placement: Placement,
    *,
    camera: CameraConfig,
    markers: MarkerLayout,
    kind: str,
    folder: Path | None = None,
) -> BuiltModel:
    """The model :func:`~apvlm.world.sim.builder.build_model` compiles for these arguments,
    loaded from the cache when it holds one of ``kind`` (and put there when it does not).

    Args:
        robot_mjcf, robot, placement, camera, markers: As for :func:`~apvlm.world.sim.builder.build_model`.
        kind: What the model is compiled from but the placement (:func:`~apvlm.world.sim.pool.model_kind`).
        folder: The cache folder (default :func:`cache_folder`; None there: no cache).
    """
    folder = folder if folder is not None else cache_folder()
    if folder is None:
        return build_model(robot_mjcf, robot, placement, camera=camera, markers=markers)
    spec = robot_spec_file(robot_mjcf, robot)  # a few ms: parsed, not compiled
    path = folder / (cache_key(kind, spec, robot_mjcf) + _SUFFIX)
    model = _load(path)
    if model is None:
        built = build_model(robot_mjcf, robot, placement, camera=camera, markers=markers)
        _save(built.model, path)
        return built
    built = index_model(model, robot, placement, user_statistics=user_statistics(spec))
    place_objects(built, placement)
    return built


def _load(path: Path) -> mujoco.MjModel | None:
    """The model saved at ``path``, or None when there is none or it does not load."""
    if not path.is_file():
        return None
    try:
        model = mujoco.MjModel.from_binary_path(str(path))
    except Exception:  # cut short, corrupt, another MuJoCo's: compiled again and replaced
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # used now: the last to go
    return model


def _save(model: mujoco.MjModel, path: Path) -> None:
    """Write ``model`` to ``path`` whole or not at all (:func:`~apvlm.core.files.write_atomic`),
    then bound the folder; a folder that cannot be written is left as it is."""
    buffer = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, buffer.tobytes())
    except OSError:
        return
    _bound(path.parent, keep=path)


def _bound(folder: Path, *, keep: Path, max_bytes: int = MAX_BYTES) -> None:
    """Remove the least recently used models of ``folder`` until it holds ``max_bytes`` or less
    (``keep``, just written, stays)."""
    entries = []
    for file in folder.glob("*" + _SUFFIX):
        try:
            stat = file.stat()
        except OSError:
            continue
        entries.append((stat.st_mtime_ns, stat.st_size, file))
    total = sum(size for _, size, _ in entries)
    for _, size, file in sorted(entries):
        if total <= max_bytes:
            break
        if file == keep:
            continue
        file.unlink(missing_ok=True)
        total -= size
