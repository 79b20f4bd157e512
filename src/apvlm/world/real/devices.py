"""What a real world is built from: an arm and a camera, each behind its own small protocol.

Every driver (franky for the Franka, ur_rtde for the UR, pyrealsense2, OpenCV ``VideoCapture``,
the twin camera) implements one of these; :class:`~apvlm.world.real.world.RealWorld` composes
them with the hand-eye transform and the digital twin, and never talks to a driver directly.

Frames: an arm reports its flange in its *controller's* frames (``T_ctrl_flange``: the
controller's base frame to the flange frame its driver names); :mod:`apvlm.world.real.frames`
holds the fixed transforms between those frames and the twin model's base and flange.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from apvlm.core.errors import ApvlmError, ConfigError
from apvlm.perception.camera import Intrinsics

__all__ = ["Arm", "ArmFault", "ArmConnectionError", "Camera", "CameraError", "Frame"]


class ArmConnectionError(ConfigError):
    """The arm cannot be reached or is not the arm the driver expects; the message says what to do."""


class ArmFault(ApvlmError):
    """The arm stopped or refused during a command (a reflex, a protective stop, a lost link).

    Attributes:
        kind: ``reflex``, ``protective_stop``, ``network``, ``version``, ``stopped`` (by the
            user) or ``timeout``.
        recovered: The driver cleared the fault (franky's ``recover_from_errors``, UR's
            unlock), so the arm can be commanded again.
    """

    def __init__(self, kind: str, message: str, *, recovered: bool = False) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind = kind
        self.recovered = recovered


class CameraError(ConfigError):
    """The camera cannot be opened or gave no frame; the message names the device."""


class Arm(Protocol):
    """One real arm, through its driver.

    Attributes:
        name: The driver's name (``franky``, ``ur``), as in ``--arm NAME:HOST``.
        dof: Number of arm joints, base to tip, in the twin model's joint order.
    """

    name: str
    dof: int

    def joint_positions(self) -> np.ndarray:
        """The measured joint positions (dof,) [rad]."""
        ...

    def flange_pose(self) -> np.ndarray:
        """The measured flange pose (4, 4) ``T_ctrl_flange`` in the controller's frames [m]."""
        ...

    def follow(self, q_path: np.ndarray) -> None:
        """Move through the joint waypoints ``q_path`` (N, dof) [rad] and return when stopped at the last.

        Raises:
            ArmFault: The motion was stopped or refused; the arm may have moved part of the way.
        """
        ...

    def stop(self) -> None:
        """Stop at once (decelerating as the controller allows); safe to call at any time."""
        ...

    def versions(self) -> dict[str, str]:
        """The driver library's and the controller's versions, for ``apvlm robot check`` and records."""
        ...

    def close(self) -> None:
        """Disconnect."""
        ...


@dataclass(frozen=True)
class Frame:
    """One picture from a camera.

    Attributes:
        rgb: (H, W, 3) uint8, RGB order.
        depth: (H, W) float32 [m] aligned to ``rgb`` (NaN where there is no reading), or ``None``.
    """

    rgb: np.ndarray
    depth: np.ndarray | None = None


class Camera(Protocol):
    """A camera on the arm's flange.

    Attributes:
        name: ``realsense``, ``usb:N`` or ``twin``.
        intrinsics: The colour stream's intrinsics (its images are this size).
    """

    name: str
    intrinsics: Intrinsics

    def capture(self, *, depth: bool = False) -> Frame:
        """A fresh frame (taken after this call, not one buffered before).

        Args:
            depth: Give the depth image as well, when the camera has one; without it the
                frame's depth is ``None``.

        Raises:
            CameraError: No frame arrived in time.
        """
        ...

    def close(self) -> None:
        """Release the device."""
        ...
