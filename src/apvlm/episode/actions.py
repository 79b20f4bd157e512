"""The paper's eight action spaces: what the policy may answer, and the camera pose it becomes.

=======  ====  ==========================================================================
name     grid  the policy names
=======  ====  ==========================================================================
NAP      -     nothing: no active perception, the analyzer answers from the home view
2DNA     2D    a vertex of the 2D grid, drawn without labels
2DA      2D    a vertex of the 2D grid, drawn with its "(x; y)" label
3DD      3D    a vertex of the 3D cube, "(x; y; z)"
3DC      3D    any point of the cube, in grid units (fractions allowed)
3Dx      3D    a point of the cube and a rotation of -35, 0 or +35 degrees about base x
3DxN     3D    as 3Dx, without the home image o_0 in the policy's context
3Dxy     3D    as 3Dx, and a rotation of -35, 0 or +35 degrees about base y
=======  ====  ==========================================================================

A valid action becomes a target camera pose: the camera at the point, looking straight down
(image top towards base +y), then rotated about the base x and y axes through the camera centre
(:func:`apvlm.core.geometry.look_down_rotation`). ``rot_x_deg = +35`` tilts the view towards base +y
(the top of the home image), ``rot_y_deg = +35`` towards base -x (its left).

Choices where the paper is silent (all parameters of :class:`ActionSpace`):

- Points of the continuous spaces are given in grid units, the axes of the labels: (1.5; 2; 2.5)
  lies between vertices. A VLM reads grid labels, not metres.
- The 2D grid is drawn 0.1 m above the table, as the paper says, but a camera there could not
  look into any container of the paper's scenes (their rims are 10-14 cm high) while the paper
  reports 2DA and 2DNA succeeding in Exp1 Scene 1; so a 2D vertex moves the camera to the vertex's
  (x, y) at ``plane_camera_height`` (0.3 m, the cube's top), looking down.
- 3D vertices and points lower than ``min_camera_height`` (0.05 m; the cube's floor lies on the
  table) are refused as outside the action space.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from apvlm.core.errors import ApvlmError, ConfigError
from apvlm.core.geometry import as_xyz, look_down_rotation, make_transform
from apvlm.perception.errors import GridError
from apvlm.perception.grid import Grid, GridSpec, Vertex, grid_spec

__all__ = [
    "ActionSpace",
    "ACTION_SPACES",
    "Action",
    "ActionError",
    "action_space",
    "action_from_reply",
    "candidate_actions",
    "lowest_level",
    "make_grid",
]


@dataclass(frozen=True)
class ActionSpace:
    """One of the paper's action spaces.

    Attributes:
        name: ``NAP``, ``2DNA``, ``2DA``, ``3DD``, ``3DC``, ``3Dx``, ``3DxN`` or ``3Dxy``.
        grid: ``"2D"``, ``"3D"``, or ``None`` (NAP).
        target: ``"vertex"`` or ``"point"``; ``None`` for NAP.
        rotations: Axes the policy may rotate about: ``()``, ``("x",)`` or ``("x", "y")``.
        labels: Whether the overlay labels the vertices (False only for 2DNA).
        home_image: Whether the policy sees o_0 besides the current overlay (False for 3DxN).
        rotation_deg: Size of one rotation step [deg] (paper: 35).
        plane_camera_height: Camera height for 2D vertices [m] (see the module docs).
        min_camera_height: Lowest camera position allowed [m].
    """

    name: str
    grid: Literal["2D", "3D"] | None
    target: Literal["vertex", "point"] | None
    rotations: tuple[str, ...] = ()
    labels: bool = True
    home_image: bool = True
    rotation_deg: float = 35.0
    plane_camera_height: float = 0.3
    min_camera_height: float = 0.05

    @property
    def moves(self) -> bool:
        """False for NAP, which never moves."""
        return self.target is not None

    def rotation_options(self) -> list[tuple[int, int]]:
        """Allowed (rot_x_deg, rot_y_deg) pairs."""
        step = int(round(self.rotation_deg))
        xs = (-step, 0, step) if "x" in self.rotations else (0,)
        ys = (-step, 0, step) if "y" in self.rotations else (0,)
        return list(itertools.product(xs, ys))


ACTION_SPACES: dict[str, ActionSpace] = {
    "NAP": ActionSpace("NAP", None, None),
    "2DNA": ActionSpace("2DNA", "2D", "vertex", labels=False),
    "2DA": ActionSpace("2DA", "2D", "vertex"),
    "3DD": ActionSpace("3DD", "3D", "vertex"),
    "3DC": ActionSpace("3DC", "3D", "point"),
    "3Dx": ActionSpace("3Dx", "3D", "point", rotations=("x",)),
    "3DxN": ActionSpace("3DxN", "3D", "point", rotations=("x",), home_image=False),
    "3Dxy": ActionSpace("3Dxy", "3D", "point", rotations=("x", "y")),
}


def action_space(name: str) -> ActionSpace:
    """The action space called ``name``; :class:`ConfigError` listing the choices otherwise."""
    try:
        return ACTION_SPACES[name]
    except KeyError:
        raise ConfigError(f"unknown action space {name!r}; choose one of {' '.join(ACTION_SPACES)}") from None


def make_grid(space: ActionSpace, T_base_marker: np.ndarray) -> Grid | None:
    """The grid an action space draws and moves on (``None`` for NAP).

    Args:
        space: The action space; its ``grid`` picks the paper's 2D or 3D grid.
        T_base_marker: (4, 4) pose of the grid's anchor, the layout's reference marker [m, base].
    """
    if space.grid is None:
        return None
    return Grid(grid_spec(space.grid), T_base_marker)


class ActionError(ApvlmError, ValueError):
    """A reply names no action of the space; the message is what the model is told."""


@dataclass(frozen=True)
class Action:
    """A validated action.

    Attributes:
        space: The action space it belongs to.
        grid_coords: (3,) position in grid units (x, y, level); integers for vertices.
        position_base: (3,) camera position [m], base frame.
        rot_x_deg, rot_y_deg: Rotations about the base axes [deg].
        vertex: The vertex label, for vertex spaces; ``None`` for points.
    """

    space: str
    grid_coords: tuple[float, float, float]
    position_base: tuple[float, float, float]
    rot_x_deg: int = 0
    rot_y_deg: int = 0
    vertex: str | None = None

    def camera_pose(self) -> np.ndarray:
        """Target T_base_cam (4, 4), OpenCV axes."""
        R = look_down_rotation(rot_x_rad=np.deg2rad(self.rot_x_deg), rot_y_rad=np.deg2rad(self.rot_y_deg))
        return make_transform(R, self.position_base)

    def describe(self) -> str:
        """Short text for logs and prompts, e.g. ``(1; 2; 2)`` or ``(1.5; 2; 2) rot x +35``."""
        where = self.vertex or "(" + "; ".join(f"{c:g}" for c in self.grid_coords) + ")"
        rotations = [
            f"rot {axis} {value:+d}" for axis, value in (("x", self.rot_x_deg), ("y", self.rot_y_deg)) if value
        ]
        return " ".join([where, *rotations])


def _height_at(grid: Grid, level: float) -> float:
    """Height [m] above the anchor of a (fractional) level index."""
    heights = np.asarray(grid.spec.heights)
    return float(np.interp(level, np.arange(len(heights)), heights))


def lowest_level(space: ActionSpace, grid: Grid) -> float:
    """The lowest level z (grid units, fractional) a 3D point may lie at: where the camera is at
    ``min_camera_height`` (0.5 on the paper's cube, whose level 0 is the table); 0 when the whole
    cube is allowed. The policy's text and its reply schema both state this bound.
    """
    heights = np.asarray(grid.heights_base, dtype=float)  # base z of each level [m]
    if space.min_camera_height <= heights[0] or len(heights) == 1:
        return 0.0
    return round(float(np.interp(space.min_camera_height, heights, np.arange(len(heights)))), 6)


def _position(space: ActionSpace, grid: Grid, coords: np.ndarray) -> np.ndarray:
    """Camera position (3,) [m, base frame] for grid coordinates (x, y, level)."""
    spacing = grid.spec.spacing_xy
    offset = np.asarray(grid.spec.offset)
    local = np.array([offset[0] + coords[0] * spacing, offset[1] + coords[1] * spacing, 0.0, 1.0])
    if space.grid == "3D":
        local[2] = offset[2] + _height_at(grid, coords[2])
    position = (grid.T_base_marker @ local)[:3]
    if space.grid == "2D":
        position[2] = space.plane_camera_height  # above the table, whatever the plane's height
    return position


def _check_rotations(space: ActionSpace, rot_x: int, rot_y: int) -> None:
    step = int(round(space.rotation_deg))
    for axis, value in (("x", rot_x), ("y", rot_y)):
        if value == 0:
            continue
        if axis not in space.rotations:
            raise ActionError(f"rotation about {axis} is not allowed in {space.name}; use 0")
        if value not in (-step, step):
            raise ActionError(f"rot_{axis}_deg must be -{step}, 0 or {step}, not {value}")


def action_from_reply(
    space: ActionSpace,
    grid: Grid,
    *,
    vertex: str | None = None,
    point: tuple[float, float, float] | None = None,
    rot_x_deg: int = 0,
    rot_y_deg: int = 0,
) -> Action:
    """Validate what a policy replied and turn it into an :class:`Action`.

    Raises:
        ActionError: The reply names nothing this space allows; the message says why, for the model.
    """
    if not space.moves:
        raise ActionError(f"{space.name} takes no actions")
    _check_rotations(space, int(rot_x_deg), int(rot_y_deg))
    nx, ny, nz = grid.shape
    v: Vertex | None = None  # the named vertex; None for a point
    if space.target == "vertex":
        if vertex is None:
            raise ActionError(f"{space.name} needs a vertex label like {grid.vertices[-1].label}")
        try:
            v = grid.parse_label(vertex)
        except GridError as error:
            raise ActionError(str(error)) from None
        coords = np.asarray(v.index, dtype=float)
    else:
        if point is None:
            raise ActionError(f"{space.name} needs a point [x, y, z] in grid units")
        coords = np.asarray(point, dtype=float)
        if coords.shape != (3,) or not np.all(np.isfinite(coords)):
            raise ActionError("point must be three finite numbers [x, y, z] in grid units")
        hi = np.array([nx - 1, ny - 1, nz - 1], dtype=float)
        if np.any(coords < -1e-9) or np.any(coords > hi + 1e-9):
            raise ActionError(
                f"point {coords.round(2).tolist()} is outside the cube: in grid units x and y run from 0 to "
                f"{nx - 1}, z from {lowest_level(space, grid):g} to {nz - 1}"
            )
    position = _position(space, grid, coords)
    if position[2] < space.min_camera_height - 1e-9:
        raise ActionError(
            f"{'vertex ' + v.label if v is not None else 'that point'} is on the table "
            f"(camera height {position[2]:.2f} m); choose a higher level"
            + ("" if v is not None else f", z at least {lowest_level(space, grid):g}")
        )
    return Action(
        space=space.name,
        grid_coords=as_xyz(coords),
        position_base=as_xyz(position),
        rot_x_deg=int(rot_x_deg),
        rot_y_deg=int(rot_y_deg),
        vertex=v.label if v is not None else None,
    )


def candidate_actions(space: ActionSpace, grid: Grid, *, point_step: float = 0.5) -> list[Action]:
    """A finite set of the space's actions, for the random and oracle policies.

    Vertex spaces: every vertex the camera may go to. Point spaces: a lattice of ``point_step``
    grid units (0.5: every 0.1 m with the default grid) times the allowed rotations.

    The set depends on the space, the grid's shape and anchor and the step alone, so a process
    keeps the last few it made (a sweep's episodes of one space ask for the same set again and
    again, and validating its hundreds of actions takes tens of milliseconds).
    """
    return list(_candidates(space, grid.spec, grid.T_base_marker.tobytes(), point_step))


@functools.lru_cache(maxsize=16)
def _candidates(space: ActionSpace, spec: GridSpec, T_base_marker: bytes, point_step: float) -> tuple[Action, ...]:
    """:func:`candidate_actions` on the grid ``spec`` anchored at ``T_base_marker`` (its bytes)."""
    if not space.moves:
        return ()
    grid = Grid(spec, np.frombuffer(T_base_marker).reshape(4, 4))
    nx, ny, nz = grid.shape
    if space.target == "vertex":
        coords = [v.index for v in grid.vertices]
    else:
        axes = [np.arange(0.0, n - 1 + 1e-9, point_step) for n in (nx, ny)] + [np.arange(0.0, nz - 1 + 1e-9, 1.0)]
        coords = list(itertools.product(*axes))
    out = []
    for c in coords:
        for rx, ry in space.rotation_options():
            try:
                if space.target == "vertex":
                    out.append(action_from_reply(space, grid, vertex=grid.vertex(*c).label, rot_x_deg=rx, rot_y_deg=ry))
                else:
                    out.append(action_from_reply(space, grid, point=as_xyz(c), rot_x_deg=rx, rot_y_deg=ry))
            except ActionError:
                continue  # on the table
    return tuple(out)
