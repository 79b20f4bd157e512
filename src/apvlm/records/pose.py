"""A rigid pose as records store it: a position and a unit quaternion, written once for every reader."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict

from apvlm.core.geometry import make_transform, matrix_to_quat, quat_to_matrix

__all__ = ["Pose", "vec3", "vec4"]

_DIGITS = 6  # micrometres and 1e-6 of a quaternion: far below what any reader can see


def vec3(values: Any) -> tuple[float, float, float]:
    """Three numbers (a position [m], a size) as floats rounded to 6 digits."""
    x, y, z = (round(float(c), _DIGITS) for c in values)
    return x, y, z


def vec4(values: Any) -> tuple[float, float, float, float]:
    """Four numbers (a colour, a quaternion) as floats rounded to 6 digits."""
    a, b, c, d = (round(float(v), _DIGITS) for v in values)
    return a, b, c, d


class Pose(BaseModel):
    """A pose ``T_base_<frame>`` in the base frame.

    Attributes:
        position: (3,) origin of the frame [m], base frame.
        quat_wxyz: (4,) its orientation, unit quaternion, w first.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    position: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """The pose of a (4, 4) transform, rounded to 6 digits."""
        T = np.asarray(T, dtype=float)
        return cls(position=vec3(T[:3, 3]), quat_wxyz=vec4(matrix_to_quat(T[:3, :3])))

    def matrix(self) -> np.ndarray:
        """The (4, 4) transform."""
        return make_transform(quat_to_matrix(list(self.quat_wxyz)), list(self.position))

    def forward(self) -> np.ndarray:
        """(3,) unit z axis of the frame in the base frame: a camera's optical axis (OpenCV axes)."""
        return quat_to_matrix(list(self.quat_wxyz))[:, 2]
