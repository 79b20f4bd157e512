"""What the path plots draw under the camera path: the table, objects, markers and grid of an episode.

All of it comes from the record (:attr:`apvlm.records.episode.EpisodeRecord.layout` and
``grid``): the objects as the run placed them, the run's markers, and the grid anchored where the
run's reference marker lay. A record without a layout (written without its world) leaves the
table and objects out; the path is still drawn.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from apvlm.records.episode import EpisodeRecord
from apvlm.records.scene import BoxRecord, PartRecord

__all__ = ["ObjectOutline", "SceneLayout", "scene_layout"]

_UNIT_SPHERE = np.array(
    [
        [np.cos(a) * np.cos(b), np.sin(a) * np.cos(b), np.sin(b)]
        for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)
        for b in np.linspace(-np.pi / 2, np.pi / 2, 7)
    ]
)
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
        objects: The scene's objects (empty when the record has no layout).
        markers_base: (K, 3) marker centres [m].
        marker_size: Marker side [m].
        grid_vertices_base: (V, 3) grid vertices [m] (empty for NAP and baselines).
        grid_edges: (E, 2) vertex index pairs of the grid lines.
        table: The table top's box, or None when unknown.
        note: Why something is missing, or ``""``.
    """

    objects: tuple[ObjectOutline, ...]
    markers_base: np.ndarray
    marker_size: float
    grid_vertices_base: np.ndarray
    grid_edges: np.ndarray
    table: BoxRecord | None = None
    note: str = ""


def _part_points(part: PartRecord) -> np.ndarray:
    """(N, 3) surface points of one primitive [m], base frame."""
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
    T = part.pose.matrix()
    return local @ T[:3, :3].T + T[:3, 3]


def scene_layout(record: EpisodeRecord) -> SceneLayout:
    """The table layout of an episode record."""
    layout = record.layout
    if layout is None:
        objects: tuple[ObjectOutline, ...] = ()
        markers, marker_size, table = np.empty((0, 3)), 0.0, None
        note = "table and objects not drawn: the record has no layout (it was written without its world)"
    else:
        objects = tuple(
            ObjectOutline(o.name, np.vstack([_part_points(p) for p in o.parts]), o.rgba, o.target)
            for o in layout.objects
            if o.parts
        )
        markers = np.array([m.pose.position for m in layout.markers], dtype=float).reshape(-1, 3)
        marker_size, table, note = layout.marker_size, layout.table, ""
    if record.grid is None:
        vertices, edges = np.empty((0, 3)), np.empty((0, 2), dtype=int)
    else:
        vertices, edges = record.grid.positions_array(), record.grid.edges_array()
    return SceneLayout(objects, markers, marker_size, vertices, edges, table, note)
