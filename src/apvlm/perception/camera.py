"""Pinhole camera model: intrinsics, projection, and the MuJoCo <-> OpenCV axis change.

Every camera frame in apvlm is OpenCV's: x right, y down, z forward (the optical axis).
MuJoCo cameras look along their -z with y up; :func:`mujoco_to_opencv` is the one place where
that difference is handled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apvlm.core.geometry import invert_transform

__all__ = ["Intrinsics", "R_MJCAM_CV", "mujoco_to_opencv", "opencv_to_mujoco", "project_points"]

# Rotation from the OpenCV camera frame to the MuJoCo camera frame (a half turn about x).
R_MJCAM_CV = np.diag([1.0, -1.0, -1.0])


def mujoco_to_opencv(R_base_mjcam: np.ndarray) -> np.ndarray:
    """Orientation of a MuJoCo camera (3, 3) -> orientation of the same camera in OpenCV axes."""
    return R_base_mjcam @ R_MJCAM_CV


def opencv_to_mujoco(R_base_cam: np.ndarray) -> np.ndarray:
    """Orientation of an OpenCV camera (3, 3) -> the orientation MuJoCo needs for that camera."""
    return R_base_cam @ R_MJCAM_CV.T


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of an image of ``width`` x ``height`` pixels.

    Attributes:
        width: Image width in [px].
        height: Image height in [px].
        fx, fy: Focal lengths in [px].
        cx, cy: Principal point in [px] (pixel centres at integer coordinates, OpenCV style).
        dist: Distortion coefficients in OpenCV order (k1, k2, p1, p2[, k3...]); zeros in sim.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @classmethod
    def from_fovy(cls, *, width: int, height: int, fovy_deg: float) -> Intrinsics:
        """Square-pixel intrinsics with vertical field of view ``fovy_deg``, centred as MuJoCo renders."""
        f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
        return cls(width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """Camera matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view in [deg]."""
        return float(np.rad2deg(2.0 * np.arctan(0.5 * self.height / self.fy)))

    @property
    def distortion(self) -> np.ndarray:
        """Distortion coefficients as the float array OpenCV expects."""
        return np.asarray(self.dist, dtype=float)


def project_points(
    points_base: np.ndarray, T_base_cam: np.ndarray, intrinsics: Intrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project base-frame points into the image (no distortion).

    Args:
        points_base: (N, 3) points in [m], base frame.
        T_base_cam: (4, 4) camera pose (OpenCV axes) in the base frame.
        intrinsics: The camera's intrinsics.

    Returns:
        ``(uv, in_front, in_image)``: (N, 2) pixel coordinates (NaN for points behind the camera),
        (N,) bool for points in front of the camera, and (N,) bool for points that are in front
        and inside the image bounds.
    """
    points_base = np.asarray(points_base, dtype=float).reshape(-1, 3)
    T_cam_base = invert_transform(T_base_cam)
    p_cam = points_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    in_front = p_cam[:, 2] > 1e-6
    uv = np.full((len(p_cam), 2), np.nan)
    z = p_cam[in_front, 2]
    uv[in_front, 0] = intrinsics.fx * p_cam[in_front, 0] / z + intrinsics.cx
    uv[in_front, 1] = intrinsics.fy * p_cam[in_front, 1] / z + intrinsics.cy
    in_image = in_front.copy()
    in_image[in_front] = (
        (uv[in_front, 0] >= -0.5)
        & (uv[in_front, 0] <= intrinsics.width - 0.5)
        & (uv[in_front, 1] >= -0.5)
        & (uv[in_front, 1] <= intrinsics.height - 0.5)
    )
    return uv, in_front, in_image
