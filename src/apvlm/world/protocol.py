"""What every world (simulated or real) gives the agent: observations and camera motions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from apvlm.perception.camera import Intrinsics

__all__ = ["Observation", "Motion", "World"]


@dataclass(frozen=True)
class Observation:
    """One look through the wrist camera.

    Attributes:
        rgb: (H, W, 3) uint8 image.
        depth: (H, W) float32 depth along the optical axis [m]; ``None`` when the camera has none.
        T_base_cam: (4, 4) camera pose (OpenCV axes) in the base frame, from forward kinematics.
        intrinsics: The camera's intrinsics.
        q: The arm's joint configuration [rad].
    """

    rgb: np.ndarray = field(repr=False)
    depth: np.ndarray | None = field(repr=False)
    T_base_cam: np.ndarray
    intrinsics: Intrinsics
    q: np.ndarray


@dataclass(frozen=True)
class Motion:
    """Outcome of a request to move the camera.

    Attributes:
        ok: The camera reached the target; when False the arm did not move.
        reason: ``None`` when ok, else why the motion was refused (``unreachable``,
            ``collision at goal: ...``, ``collision on path: ...``, ``outside workspace: ...``).
        camera_path: (N, 3) camera positions along the executed path [m] (empty when refused).
        length: Camera path length [m].
        duration: Execution time at the configured joint speed [s].
    """

    ok: bool
    reason: str | None
    camera_path: np.ndarray = field(repr=False)
    length: float
    duration: float


class World(Protocol):
    """The interface the agent drives; implemented by the simulator and by real robots."""

    intrinsics: Intrinsics

    def observe(self) -> Observation:
        """Take an image from where the camera is now."""
        ...

    def move_camera(self, T_base_cam: np.ndarray) -> Motion:
        """Move the camera to ``T_base_cam`` (4, 4), OpenCV axes, base frame; refuses unsafe targets."""
        ...

    def go_home(self) -> Motion:
        """Move the camera to the home view."""
        ...
