"""Rigid-body helpers shared by every part of apvlm.

Conventions (see docs/frames.md): metres and radians, quaternions in wxyz order, 4x4 homogeneous
transforms named ``T_<to>_<from>`` so that ``p_to = T_to_from @ p_from``. Euler angles are
extrinsic xyz (about the fixed base axes, x first), the convention of the scene files.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = [
    "as_xyz",
    "euler_xyz_to_matrix",
    "matrix_to_euler_xyz",
    "matrix_to_quat",
    "quat_to_matrix",
    "make_transform",
    "invert_transform",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_angle",
    "slerp",
    "look_down_rotation",
    "look_at_rotation",
    "path_length",
]


def rot_x(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about the x axis by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about the y axis by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about the z axis by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_xyz_to_matrix(angles: npt.ArrayLike) -> np.ndarray:
    """Extrinsic xyz Euler angles [rad] (rotate about base x, then base y, then base z)."""
    ax, ay, az = (float(a) for a in np.asarray(angles, dtype=float))
    return rot_z(az) @ rot_y(ay) @ rot_x(ax)


def matrix_to_euler_xyz(R: np.ndarray) -> np.ndarray:
    """Extrinsic xyz Euler angles (3,) [rad] of a rotation matrix; the inverse of :func:`euler_xyz_to_matrix`."""
    R = np.asarray(R, dtype=float)
    ay = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        return np.array([np.arctan2(R[2, 1], R[2, 2]), ay, np.arctan2(R[1, 0], R[0, 0])])
    return np.array([0.0, ay, np.arctan2(-R[0, 1], R[1, 1])])  # gimbal lock: x folded into z


def quat_to_matrix(quat_wxyz: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion given as wxyz."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion wxyz (w >= 0) of a rotation matrix (3, 3)."""
    R = np.asarray(R, dtype=float)
    trace = np.trace(R)
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    quat = np.asarray(q)
    quat /= np.linalg.norm(quat)
    return quat if quat[0] >= 0.0 else -quat


def make_transform(R: np.ndarray, t: npt.ArrayLike) -> np.ndarray:
    """Homogeneous transform (4, 4) from a rotation (3, 3) and a translation (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float)
    return T


def as_xyz(point: npt.ArrayLike) -> tuple[float, float, float]:
    """A point or vector of three numbers (e.g. (3,) [m]) as three Python floats, for frozen records.

    Raises:
        ValueError: ``point`` does not hold exactly three numbers.
    """
    x, y, z = np.asarray(point, dtype=float).reshape(3)
    return float(x), float(y), float(z)


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (4, 4): ``T_b_a`` from ``T_a_b``."""
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of the relative rotation between two orientations (3, 3).

    Computed on rotation matrices, so it is immune to the quaternion sign ambiguity
    (q and -q give the same angle).
    """
    R = R_a.T @ R_b
    cos = (np.trace(R) - 1.0) / 2.0
    sin = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(sin, cos))  # accurate near 0 and pi, unlike arccos


def slerp(R_0: np.ndarray, R_1: np.ndarray, s: float) -> np.ndarray:
    """The orientation (3, 3) a fraction ``s`` of the way from ``R_0`` to ``R_1``, turning about one
    fixed axis the shorter way round (spherical linear interpolation)."""
    w, *xyz = matrix_to_quat(R_0.T @ R_1)  # w >= 0: the shorter way
    v = np.asarray(xyz)
    sin_half = float(np.linalg.norm(v))
    if sin_half == 0.0:
        return np.array(R_0, dtype=float)
    half = s * np.arctan2(sin_half, w)
    return np.asarray(R_0 @ quat_to_matrix([np.cos(half), *(np.sin(half) * v / sin_half)]))


def look_down_rotation(*, rot_x_rad: float = 0.0, rot_y_rad: float = 0.0) -> np.ndarray:
    """Orientation ``R_base_cam`` (3, 3) of an OpenCV camera looking straight down, then tilted.

    Looking down means the optical axis (camera +z) points along base -z, with image right
    (camera +x) along base +x and image down (camera +y) along base -y, so the top of the image
    faces away from the robot. ``rot_x_rad`` and ``rot_y_rad`` then rotate the camera about the
    base x and y axes through its own centre (the paper's 3Dx / 3Dxy rotations).
    """
    R_down = rot_x(np.pi)
    return rot_y(rot_y_rad) @ rot_x(rot_x_rad) @ R_down


def look_at_rotation(eye: np.ndarray, target: np.ndarray, *, up: np.ndarray | None = None) -> np.ndarray:
    """Orientation ``R_base_cam`` (3, 3) of an OpenCV camera at ``eye`` looking at ``target``.

    ``up`` (base frame) is the direction that appears at the top of the image; by default base +z.
    When the view is (nearly) along ``up``, base +y (or base +z) is used instead.
    """
    z = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float) / np.linalg.norm(up)
    if abs(z @ up) > 0.99:  # looking along `up`: fall back to the other of base z and base y
        up = np.array([0.0, 1.0, 0.0]) if abs(z[2]) > 0.7 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def path_length(points: np.ndarray) -> float:
    """Length [m] of a polyline of positions (N, 3); 0 for fewer than two points."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
