"""The AP-VLM action spaces as Gymnasium spaces, and back.

=========================  ===================================================================
AP-VLM space               Gymnasium action
=========================  ===================================================================
NAP                        ``Discrete(1)``: stay (NAP never moves)
2DNA, 2DA, 3DD (vertices)  ``Discrete(n)``: the n vertices the camera may go to, in
                           :func:`~apvlm.episode.actions.candidate_actions` order
3DC                        ``Box(3)``: a point of the cube in grid units (x, y, level)
3Dx, 3DxN                  ``Dict(point=Box(3), rot_x=Discrete(3))``: rotation index 0, 1, 2 is
                           -35, 0, +35 degrees about base x
3Dxy                       as 3Dx, and ``rot_y=Discrete(3)`` about base y
=========================  ===================================================================

The point box starts at the lowest level the camera may take (``min_camera_height``), so every
sample of the box is an action of the space; whether the arm can reach it is the world's to say.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from apvlm.core.errors import ConfigError
from apvlm.episode.actions import Action, ActionSpace, action_from_reply, candidate_actions
from apvlm.perception.grid import Grid

__all__ = ["ActionMapping"]


class ActionMapping:
    """The Gymnasium space of an AP-VLM action space on a grid, and the decoding of its samples.

    Args:
        space: The AP-VLM action space.
        grid: The grid it moves on (``None`` only for NAP).
    """

    def __init__(self, space: ActionSpace, grid: Grid | None) -> None:
        self.space = space
        self.grid = grid
        self.vertices: list[Action] = []
        self.gym_space: spaces.Space[Any]
        if not space.moves:
            self.gym_space = spaces.Discrete(1)
            return
        if grid is None:
            raise ConfigError(f"action space {space.name} needs a grid")
        if space.target == "vertex":
            self.vertices = candidate_actions(space, grid)
            self.gym_space = spaces.Discrete(len(self.vertices))
            return
        nx, ny, nz = grid.shape
        heights = np.asarray(grid.spec.heights, dtype=float) + grid.spec.offset[2]
        lowest = float(np.interp(space.min_camera_height, heights, np.arange(len(heights))))
        # float32 rounding must not push a sample of the box under the lowest level: decode clips
        self._low, self._high = np.array([0.0, 0.0, lowest]), np.array([nx - 1.0, ny - 1.0, nz - 1.0])
        point = spaces.Box(low=self._low.astype(np.float32), high=self._high.astype(np.float32), dtype=np.float32)
        if not space.rotations:
            self.gym_space = point
            return
        parts: dict[str, spaces.Space[Any]] = {"point": point}
        for axis in space.rotations:
            parts[f"rot_{axis}"] = spaces.Discrete(3)
        self.gym_space = spaces.Dict(parts)

    def _rotation(self, index: Any) -> int:
        step = int(round(self.space.rotation_deg))
        return (-step, 0, step)[int(index)]

    def decode(self, action: Any) -> Action | None:
        """The AP-VLM action of a sample of :attr:`gym_space` (``None`` for NAP).

        Raises:
            apvlm.episode.actions.ActionError: The sample names nothing the space allows.
        """
        if not self.space.moves:
            return None
        assert self.grid is not None
        if self.space.target == "vertex":
            return self.vertices[int(action)]
        if isinstance(action, dict):
            point, rot_x, rot_y = action["point"], action.get("rot_x", 1), action.get("rot_y", 1)
        else:
            point, rot_x, rot_y = action, 1, 1
        point = tuple(float(c) for c in np.clip(np.asarray(point, dtype=float), self._low, self._high))
        return action_from_reply(
            self.space, self.grid, point=point, rot_x_deg=self._rotation(rot_x), rot_y_deg=self._rotation(rot_y)
        )
