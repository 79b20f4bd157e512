"""The grid an episode's policy was shown, as records store it: spec, anchor, vertices and lines.

The grid is the run's own (:attr:`apvlm.episode.loop.Episode.grid`), anchored where that run's
reference marker lay, so a run with its own marker layout is drawn with its own grid.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from apvlm.records.pose import Pose, vec3

__all__ = ["GridRecord"]


class GridRecord(BaseModel):
    """A placed grid.

    Attributes:
        kind: ``2D`` or ``3D``.
        shape: Vertices along x, y and z.
        size_xy: Extent along the anchor's x and y [m].
        spacing_xy: Distance between neighbouring vertices [m].
        heights: Heights of the levels above the anchor [m], lowest first.
        offset: Position of vertex (0; 0) at height 0 in the anchor frame [m].
        anchor: ``T_base_marker`` of the reference marker the grid is placed on.
        labels: Vertex labels in id order (``"(x; y)"`` or ``"(x; y; z)"``).
        positions: (V, 3) vertex positions in id order [m], base frame.
        edges: (E, 2) vertex id pairs of the grid lines.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["2D", "3D"]
    shape: tuple[int, int, int]
    size_xy: tuple[float, float]
    spacing_xy: float
    heights: tuple[float, ...]
    offset: tuple[float, float, float]
    anchor: Pose
    labels: tuple[str, ...]
    positions: tuple[tuple[float, float, float], ...]
    edges: tuple[tuple[int, int], ...]

    @classmethod
    def from_grid(cls, grid: Any) -> GridRecord:
        """The record of a :class:`apvlm.perception.grid.Grid`."""
        spec = grid.spec
        nx, ny, nz = (int(n) for n in grid.shape)
        sx, sy = (float(s) for s in spec.size_xy)
        return cls(
            kind=spec.kind,
            shape=(nx, ny, nz),
            size_xy=(sx, sy),
            spacing_xy=float(spec.spacing_xy),
            heights=tuple(float(h) for h in spec.heights),
            offset=vec3(spec.offset),
            anchor=Pose.from_matrix(grid.T_base_marker),
            labels=tuple(v.label for v in grid.vertices),
            positions=tuple(vec3(p) for p in grid.positions_base),
            edges=tuple((int(a), int(b)) for a, b in grid.edges()),
        )

    def positions_array(self) -> np.ndarray:
        """(V, 3) vertex positions [m], base frame."""
        return np.asarray(self.positions, dtype=float).reshape(-1, 3)

    def edges_array(self) -> np.ndarray:
        """(E, 2) vertex id pairs."""
        return np.asarray(self.edges, dtype=int).reshape(-1, 2)
