"""Compiled models and their renderers, kept by a process for the next world of the same scene.

A world's model is compiled from the robot's MJCF, the table, the markers, the wrist camera and
the scene's objects (:func:`~apvlm.world.sim.builder.build_model`, 1.5-2 s on a 2-core machine,
or 0.15-0.25 s to load from the disk cache, :mod:`~apvlm.world.sim.model_cache`), and its
renderer is a GL context with the meshes uploaded (0.2-0.5 s to make, more on a busy machine,
and llvmpipe compiles its shaders at a context's first frames). Two worlds of the same scene, robot, robot model, camera and
markers differ only in where the trial's jitter puts the objects, which are static bodies. So a
closed world hands its model and renderers to :data:`POOL`, and the next world of that kind in the
process takes them and moves the objects (:func:`~apvlm.world.sim.builder.place_objects`): the
model is then, array for array, what a fresh compile of its placement gives, and renders and
plans as one would.

A world holds what it took until it is closed; a world of the same kind built meanwhile
builds its own, and the pool keeps one set per kind, for the :data:`POOL_SIZE` kinds returned
last. A set is about 150 MiB (the model 30-45 MiB, the GL and render contexts with the meshes
uploaded the rest), so a world of a kind the pool does not hold first closes the sets that its
own would push out: a process holds at most ``POOL_SIZE`` sets (one world's and the idle ones)
while it has one world open.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apvlm.core.scene import Scene
from apvlm.perception.marker_layout import MarkerLayout
from apvlm.world.sim.builder import BuiltModel, place_objects
from apvlm.world.sim.placement import Placement
from apvlm.world.sim.render import SceneRenderer
from apvlm.world.sim.robots import CameraConfig, RobotSpec

__all__ = ["POOL", "POOL_SIZE", "ModelPool", "Pooled", "model_kind"]

POOL_SIZE = 1
"""Kinds of world (scene, robot, ...) whose model and renderers a process keeps: a sweep's jobs
come scene after scene, so a worker's next job is mostly of the kind it just ran, and a kind it
meets again loads its model from the disk cache (:mod:`~apvlm.world.sim.model_cache`)."""


def model_kind(scene: Scene, robot: RobotSpec, robot_mjcf: Path, *, camera: CameraConfig, markers: MarkerLayout) -> str:
    """Names everything a world's model is compiled from but the trial's jitter: the scene file,
    the robot and its MJCF file (path, size and modification time), the camera and the markers
    (their poses included)."""
    h = hashlib.sha256()
    stat = os.stat(robot_mjcf)
    parts = (
        scene.model_dump_json(),
        repr(robot),
        f"{Path(robot_mjcf).resolve()}|{stat.st_size}|{stat.st_mtime_ns}",
        repr(camera),
        repr(markers),
    )
    for part in parts:
        h.update(part.encode() + b"\0")
    for marker in markers.markers:
        h.update(np.ascontiguousarray(marker.T_base_marker, dtype=float).tobytes())
    return h.hexdigest()


@dataclass
class Pooled:
    """A compiled model and the renderers made for it, lent to one world at a time.

    Attributes:
        built: The compiled model and its indices.
        renderer: The wrist camera's renderer (full resolution).
        lookahead: Lower-resolution renderers by downscale, made when a world first needs one
            (sharing the contexts of ``renderer``).
    """

    built: BuiltModel
    renderer: SceneRenderer
    lookahead: dict[int, SceneRenderer] = field(default_factory=dict)
    _cameras: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # as compiled: renders from a free pose move the free camera in the model
        self._cameras = (self.built.model.cam_pos.copy(), self.built.model.cam_quat.copy())

    def place(self, placement: Placement) -> None:
        """Make the model what :func:`~apvlm.world.sim.builder.build_model` compiles for
        ``placement``: the cameras as compiled, the objects moved."""
        model = self.built.model
        model.cam_pos[:], model.cam_quat[:] = self._cameras
        place_objects(self.built, placement)

    def close(self) -> None:
        """Release the renderers' GL contexts (the look-ahead ones, which share them, first)."""
        for renderer in self.lookahead.values():
            renderer.close()
        self.lookahead.clear()
        self.renderer.close()


class ModelPool:
    """A process's idle :class:`Pooled` sets, one per kind (:func:`model_kind`), thread-safe.

    Args:
        size: Kinds kept; returning one more closes the least recently returned.
    """

    def __init__(self, size: int = POOL_SIZE) -> None:
        self.size = size
        self._idle: OrderedDict[str, Pooled] = OrderedDict()
        self._lock = threading.Lock()
        self._closes_at_exit = False

    def take(self, kind: str) -> Pooled | None:
        """The idle set of ``kind``, now the caller's; None when there is none, after closing the
        sets least recently returned that the caller's own set would push out when given back
        (so they are not held beside the one it builds)."""
        closing = []
        with self._lock:
            pooled = self._idle.pop(kind, None)
            if pooled is None:
                while self._idle and len(self._idle) >= self.size:
                    closing.append(self._idle.popitem(last=False)[1])
        for unused in closing:
            unused.close()
        return pooled

    def give_back(self, kind: str, pooled: Pooled) -> None:
        """Keep ``pooled`` for the next world of ``kind`` (closed instead when one is kept already)."""
        closing = []
        with self._lock:
            if not self._closes_at_exit:
                # registered after a renderer was made, so after MuJoCo's EGL display terminator
                # (registered at the first GL context): exit handlers run last registered first,
                # so the idle sets are closed while the display is still there
                atexit.register(self.clear)
                self._closes_at_exit = True
            if kind in self._idle:
                closing.append(pooled)
            else:
                self._idle[kind] = pooled
                while len(self._idle) > self.size:
                    closing.append(self._idle.popitem(last=False)[1])
        for unused in closing:
            unused.close()

    def clear(self) -> None:
        """Close every idle set."""
        with self._lock:
            idle = list(self._idle.values())
            self._idle.clear()
        for pooled in idle:
            pooled.close()


POOL = ModelPool()
"""The process's pool (:class:`~apvlm.world.sim.world.SimWorld` takes from it and gives back to it)."""
