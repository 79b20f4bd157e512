"""What the path plots draw under the camera path: the objects, markers and grid of an episode.

Everything is rebuilt from the record without a simulator: the objects are placed from the scene
file and the trial seed exactly as :class:`~apvlm.world.sim.world.SimWorld` places them
(:func:`apvlm.world.sim.placement.place_scene` with ``default_rng(seed)``), and the grid is the
action space's grid on the default reference marker. A scene file that is no longer where the
record says leaves the objects out; the path is still drawn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

__all__ = ["ObjectOutline", "SceneLayout", "scene_layout"]

_UNIT_SPHERE = np.array([[np.cos(a) * np.cos(b), np.sin(a) * np.cos(b), np.sin(b)]
                         for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)
                         for b in np.linspace(-np.pi / 2, np.pi / 2, 7)])
_CIRCLE = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)])


@dataclass(frozen=True)
class ObjectOutline:
    """One object as a point cloud of its surface, for outlines in any projection.

    Attributes:
        name: The object's name in the scene file.
        points_base: (N, 3) points on the object's parts [m], base frame.
        rgba: Colour, components in [0, 1].
        target: Whether this is the object the query asks about.
    """

    name: str
    points_base: np.ndarray = field(repr=False)
    rgba: tuple[float, float, float, float]
    target: bool = False

    def hull(self, axes: tuple[int, int]) -> np.ndarray:
        """(M, 2) convex outline [m] of the object projected on two base axes (0 x, 1 y, 2 z)."""
        pts = self.points_base[:, list(axes)].astype(np.float32)
        return cv2.convexHull(pts).reshape(-1, 2).astype(float)


@dataclass(frozen=True)
class SceneLayout:
    """The static things of an episode's table.

    Attributes:
        objects: The scene's objects (empty when the scene could not be loaded).
        markers_base: (K, 3) marker centres [m].
        marker_size: Marker side [m].
        grid_vertices_base: (V, 3) grid vertices [m] (empty for NAP or unknown spaces).
        grid_edges: (E, 2) vertex index pairs of the grid lines.
        note: Why something is missing, or ``""``.
    """

    objects: tuple[ObjectOutline, ...]
    markers_base: np.ndarray
    marker_size: float
    grid_vertices_base: np.ndarray
    grid_edges: np.ndarray
    note: str = ""


def _part_points(part: Any) -> np.ndarray:
    """Surface points of one primitive in its object's frame [m]."""
    size = tuple(part.size) + (0.0, 0.0, 0.0)
    if part.type == "box":
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        local = corners * np.array(size[:3])
    elif part.type in ("cylinder", "capsule"):
        r, h = size[0], size[1]
        ring = np.column_stack([_CIRCLE * r, np.zeros(len(_CIRCLE))])
        local = np.vstack([ring + [0, 0, -h], ring + [0, 0, h]])
        if part.type == "capsule":
            local = np.vstack([local, _UNIT_SPHERE * r + [0, 0, -h], _UNIT_SPHERE * r + [0, 0, h]])
    elif part.type == "sphere":
        local = _UNIT_SPHERE * size[0]
    else:  # ellipsoid
        local = _UNIT_SPHERE * np.array(size[:3])
    return local @ np.asarray(part.R).T + np.asarray(part.pos)


def _objects(scene_name: str, seed: int | None) -> tuple[tuple[ObjectOutline, ...], str]:
    from apvlm.core.scene import load_scene
    from apvlm.world.sim.placement import place_scene

    try:
        scene = load_scene(scene_name)
        placement = place_scene(scene, np.random.default_rng(seed) if seed is not None else None)
    except Exception as exc:  # noqa: BLE001 - the plot still shows the path without the objects
        return (), f"objects not drawn: scene {scene_name!r} cannot be loaded ({str(exc).splitlines()[0]})"
    outlines = []
    for placed in placement.objects:
        local = np.vstack([_part_points(p) for p in placed.shape.parts])
        T = placed.T_base_obj
        rgba = placed.spec.rgba or placed.shape.rgba
        outlines.append(ObjectOutline(placed.spec.name, local @ T[:3, :3].T + T[:3, 3], tuple(rgba),
                                      bool(placed.spec.target)))
    return tuple(outlines), ""


def scene_layout(record: dict[str, Any]) -> SceneLayout:
    """The table layout of an episode record (``scene``, ``seed``, ``action_space``)."""
    from apvlm.episode.actions import ACTION_SPACES, make_grid
    from apvlm.perception.marker_layout import default_layout

    objects, note = _objects(str(record.get("scene", "")), record.get("seed"))
    layout = default_layout()
    markers = np.array([m.position for m in layout.markers])
    space = ACTION_SPACES.get(str(record.get("action_space")))
    grid = make_grid(space, layout.reference.T_base_marker) if space is not None else None
    if grid is None:
        vertices, edges = np.empty((0, 3)), np.empty((0, 2), dtype=int)
    else:
        vertices, edges = grid.positions_base, grid.edges()
    return SceneLayout(objects, markers, layout.size, vertices, edges, note)
