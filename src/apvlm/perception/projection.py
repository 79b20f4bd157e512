"""Where the grid falls in an image: vertex pixels and line segments, clipped, never clamped.

Projection reports vertices behind the camera and outside the image instead of clamping them;
grid lines are clipped against the near plane in 3D and against the image rectangle in 2D, and
are split into pieces when the lens has distortion, so that they bend as the lens bends them.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.perception.grid import Grid

__all__ = ["NEAR_M", "GridProjection", "project_grid", "project_camera_points", "line_segments_px"]

# Points closer than this to the camera plane are cut off before projecting [m].
NEAR_M = 0.01


@dataclass(frozen=True)
class GridProjection:
    """Where each grid vertex falls in one image.

    Attributes:
        ids: (N,) vertex ids, in id order.
        uv: (N, 2) pixel coordinates [px] (with distortion); NaN for vertices behind the camera
            or outside the lens model's valid field. Never clamped to the image border.
        depth: (N,) distance along the optical axis [m]; negative behind the camera.
        in_front: (N,) vertices in front of the camera.
        in_image: (N,) vertices in front and inside the image.
    """

    ids: np.ndarray
    uv: np.ndarray
    depth: np.ndarray
    in_front: np.ndarray
    in_image: np.ndarray

    @property
    def visible_ids(self) -> tuple[int, ...]:
        """Vertices inside the image."""
        return tuple(int(i) for i in self.ids[self.in_image])

    @property
    def behind_ids(self) -> tuple[int, ...]:
        """Vertices behind the camera."""
        return tuple(int(i) for i in self.ids[~self.in_front])

    @property
    def off_image_ids(self) -> tuple[int, ...]:
        """Vertices in front of the camera but outside the image."""
        return tuple(int(i) for i in self.ids[self.in_front & ~self.in_image])


def _valid_normalized_box(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray] | None:
    """Box of normalised image coordinates (x/z, y/z) where the lens model is trusted.

    Polynomial distortion models fold back far outside the calibrated field, so a point far off
    the image can land inside it. Without distortion every direction is valid (None).
    """
    if not np.any(intrinsics.distortion):
        return None
    w, h = intrinsics.width, intrinsics.height
    border = np.array(
        [[0, 0], [w / 2, 0], [w, 0], [w, h / 2], [w, h], [w / 2, h], [0, h], [0, h / 2]], dtype=np.float64
    )
    xy = cv2.undistortPoints(border.reshape(-1, 1, 2), intrinsics.K, intrinsics.distortion).reshape(-1, 2)
    half = 0.6 * (xy.max(axis=0) - xy.min(axis=0))
    centre = 0.5 * (xy.max(axis=0) + xy.min(axis=0))
    return centre - half, centre + half


def project_camera_points(points_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N, 2) pixels [px] of camera-frame points (N, 3) [m], all in front; NaN outside the lens's valid field."""
    xy = points_cam[:, :2] / points_cam[:, 2:3]
    box = _valid_normalized_box(intrinsics)
    if box is None:
        return np.column_stack([intrinsics.fx * xy[:, 0] + intrinsics.cx, intrinsics.fy * xy[:, 1] + intrinsics.cy])
    uv = np.full((len(xy), 2), np.nan)
    ok = np.all((xy >= box[0]) & (xy <= box[1]), axis=1)
    if np.any(ok):
        projected, _ = cv2.projectPoints(points_cam[ok], np.zeros(3), np.zeros(3), intrinsics.K, intrinsics.distortion)
        uv[ok] = projected.reshape(-1, 2)
    return uv


def project_grid(grid: Grid, T_cam_base: np.ndarray, intrinsics: Intrinsics) -> GridProjection:
    """Project every vertex of a grid into the image.

    Args:
        grid: The grid (vertices in the base frame).
        T_cam_base: (4, 4) base frame in the camera frame (OpenCV axes).
        intrinsics: The camera's intrinsics, distortion included.
    """
    p_cam = grid.positions_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    in_front = p_cam[:, 2] > NEAR_M
    uv = np.full((len(p_cam), 2), np.nan)
    uv[in_front] = project_camera_points(p_cam[in_front], intrinsics)
    with np.errstate(invalid="ignore"):
        in_image = (
            in_front
            & (uv[:, 0] >= -0.5)
            & (uv[:, 0] <= intrinsics.width - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] <= intrinsics.height - 0.5)
        )
    return GridProjection(
        ids=np.arange(len(grid)), uv=uv, depth=p_cam[:, 2].copy(), in_front=in_front, in_image=in_image
    )


def _clip_near(a: np.ndarray, b: np.ndarray, near: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts of the camera-frame segments a_k-b_k, each (E, 3), with z >= near, and which have one."""
    a, b = a.copy(), b.copy()
    kept = ~((a[:, 2] < near) & (b[:, 2] < near))
    cut_a = kept & (a[:, 2] < near)
    cut_b = kept & ~cut_a & (b[:, 2] < near)
    for cut, p, q in ((cut_a, a, b), (cut_b, b, a)):
        p0, q0 = p[cut], q[cut]
        p[cut] = p0 + (q0 - p0) * (near - p0[:, 2:3]) / (q0[:, 2:3] - p0[:, 2:3])
    return a, b, kept


def _clip_rect(
    p: np.ndarray, q: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of the 2D segments p_k-q_k, each (S, 2), to the box [lo, hi], in float
    (no int overflow): the clipped starts and ends, and which segments keep a part."""
    d = q - p
    t0, t1 = np.zeros(len(p)), np.ones(len(p))
    kept = np.ones(len(p), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(2):
            for num, den in ((p[:, axis] - lo[axis], -d[:, axis]), (hi[axis] - p[:, axis], d[:, axis])):
                flat = den == 0.0
                kept &= ~(flat & (num < 0.0))
                t = num / den
                entering, leaving = ~flat & (den < 0.0), ~flat & (den > 0.0)
                # t0 and t1 only ever narrow, so a segment they cross stays rejected
                t0 = np.where(entering & (t > t0), t, t0)
                t1 = np.where(leaving & (t < t1), t, t1)
    kept &= t0 <= t1
    return p + t0[:, None] * d, p + t1[:, None] * d, kept


def line_segments_px(
    a_cam: np.ndarray, b_cam: np.ndarray, intrinsics: Intrinsics, *, pieces: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel segments of the camera-frame lines a_k-b_k [m], clipped to the near plane and the image.

    ``pieces`` > 1 splits each line before projecting, so that a distorted lens bends it.

    Args:
        a_cam: (E, 3) start of each line, camera frame [m].
        b_cam: (E, 3) its end.
        intrinsics: The camera's intrinsics.
        pieces: Pieces per line.

    Returns:
        ``(line, p, q)``: (S,) the line each segment is a piece of, (S, 2) its start and (S, 2)
        its end [px]; lines in the order given, each line's pieces in order from a to b.
    """
    a_cam, b_cam = np.asarray(a_cam, dtype=float).reshape(-1, 3), np.asarray(b_cam, dtype=float).reshape(-1, 3)
    a, b, in_front = _clip_near(a_cam, b_cam, NEAR_M)
    lines = np.flatnonzero(in_front)
    a, b = a[lines], b[lines]
    points = a[:, None, :] + np.linspace(0.0, 1.0, pieces + 1)[None, :, None] * (b - a)[:, None, :]
    uv = project_camera_points(points.reshape(-1, 3), intrinsics).reshape(len(lines), pieces + 1, 2)
    p, q = uv[:, :-1].reshape(-1, 2), uv[:, 1:].reshape(-1, 2)
    line = np.repeat(lines, pieces)
    known = ~(np.isnan(p).any(axis=1) | np.isnan(q).any(axis=1))
    lo, hi = (-0.5, -0.5), (intrinsics.width - 0.5, intrinsics.height - 0.5)
    p, q, inside = _clip_rect(p[known], q[known], lo, hi)
    return line[known][inside], p[inside], q[inside]
