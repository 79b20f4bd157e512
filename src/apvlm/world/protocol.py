"""What every world (simulated or real) gives the agent: observations, camera motions and checks.

The agent (:mod:`apvlm.episode.loop`) drives a :class:`World` and nothing else: it looks,
checks and moves the camera, reads the camera pose, anchors its grid on the marker layout and
starts from home. What only the simulator can know (target visibility, the goal view) is the
separate :class:`~apvlm.world.ground_truth.GroundTruth` protocol. :func:`apvlm.world.check.check_world`
holds an implementation to this contract.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from apvlm.core.errors import WorldHalted
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.perception.camera import Intrinsics
from apvlm.perception.marker_layout import MarkerLayout

__all__ = [
    "HOME_POSITION",
    "home_pose",
    "Observation",
    "Motion",
    "PlanCheck",
    "WorkspaceBounds",
    "World",
    "WorldHalted",
]

HOME_POSITION = (-0.1, 0.3, 0.8)
"""The paper's home camera position [m, base frame]; the home view looks straight down from it."""


def home_pose(position: tuple[float, float, float] = HOME_POSITION) -> np.ndarray:
    """T_base_cam (4, 4) of a home view: at ``position`` [m], looking straight down."""
    return make_transform(look_down_rotation(), np.asarray(position, dtype=float))


@dataclass(frozen=True)
class Observation:
    """One look through the wrist camera.

    Attributes:
        rgb: (H, W, 3) uint8 image.
        depth: (H, W) float32 depth along the optical axis [m]; ``None`` when it was not asked
            for (:meth:`World.observe`) or the camera has none.
        T_base_cam: (4, 4) camera pose (OpenCV axes) in the base frame: the simulator's forward
            kinematics, or a real arm's measured flange composed with the hand-eye transform.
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


@dataclass(frozen=True)
class PlanCheck:
    """Whether the camera could move to a target from where it is, found without moving.

    Attributes:
        ok: :meth:`World.move_camera` to the target would succeed.
        reason: ``None`` when ok, else why it would be refused (the same words as
            :attr:`Motion.reason`).
    """

    ok: bool
    reason: str | None = None


@dataclass(frozen=True)
class WorkspaceBounds:
    """The box [m, base frame] the camera is allowed in; targets outside are refused."""

    lo: tuple[float, float, float] = (-0.75, -0.3, 0.03)
    hi: tuple[float, float, float] = (0.75, 0.95, 1.0)

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` (3,) [m, base frame] lies inside the box (faces included)."""
        return bool(np.all(point >= np.asarray(self.lo)) and np.all(point <= np.asarray(self.hi)))


class World(Protocol):
    """The interface the agent drives; implemented by the simulator and by real robots.

    Attributes:
        intrinsics: The wrist camera's intrinsics (its images are ``intrinsics.height`` x
            ``intrinsics.width``).
        markers: The marker layout on the table; the grid is anchored on ``markers.reference``.
        bounds: Where the camera may go; :meth:`move_camera` refuses targets outside.
        T_base_home: (4, 4) camera pose of the home view (OpenCV axes, base frame), where every
            episode starts.
    """

    intrinsics: Intrinsics
    markers: MarkerLayout
    bounds: WorkspaceBounds
    T_base_home: np.ndarray

    @property
    def T_base_cam(self) -> np.ndarray:
        """The camera pose now: (4, 4), OpenCV axes, base frame."""
        ...

    def observe(self, *, depth: bool = False) -> Observation:
        """Take an image from where the camera is now.

        Args:
            depth: Give the depth image as well, when the camera has one; without it the
                observation's depth is ``None`` (only depth readers, such as NBV, ask: a
                simulated depth image is a second render).
        """
        ...

    def check_camera(self, T_base_cam: np.ndarray) -> PlanCheck:
        """Whether :meth:`move_camera` to ``T_base_cam`` (4, 4) would succeed; the arm does not move."""
        ...

    def move_camera(self, T_base_cam: np.ndarray) -> Motion:
        """Move the camera to ``T_base_cam`` (4, 4), OpenCV axes, base frame.

        Unsafe or unreachable targets are refused with ``Motion(ok=False, reason=...)`` and the
        arm stays where it is; a refusal is never an exception.

        Raises:
            WorldHalted: The arm faulted or was stopped while moving (real worlds only).
        """
        ...

    def go_home(self) -> Motion:
        """Move the camera to the home view :attr:`T_base_home`."""
        ...

    def approach_path(self) -> np.ndarray:
        """(N, 3) camera positions [m, base frame] of the path from the arm's ready configuration
        (its model's ready keyframe) to the home view, as the world's motion planner plans it;
        nothing moves. The ``ready`` TLP convention counts its length (docs/metrics.md), as the
        paper's TLP evidently includes the travel before the home view. Empty when no such
        path is planned.
        """
        ...

    def close(self) -> None:
        """Release the world's resources (renderers, robot and camera connections)."""
        ...
