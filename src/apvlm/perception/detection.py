"""ArUco detection: the layout's markers found in an image, each with its own pose.

:func:`detect_markers` runs OpenCV's ArUco detector with subpixel corners and solves one
IPPE_SQUARE pose per marker, keeping both of IPPE's solutions (the mirror-tilt ambiguity of a
planar square); :mod:`apvlm.perception.marker_pose` fuses them into one camera pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from apvlm.core.geometry import make_transform
from apvlm.perception.camera import Intrinsics
from apvlm.perception.marker_layout import MarkerLayout

__all__ = ["MarkerDetection", "marker_object_points", "make_detector", "detect_markers", "transform_from_rvec"]


@dataclass(frozen=True)
class MarkerDetection:
    """One marker found in an image, with its pose from its four corners alone.

    Attributes:
        id: Marker id.
        corners_px: (4, 2) corner pixels in ArUco order (the marker image's top-left, top-right,
            bottom-right, bottom-left), subpixel-refined.
        T_cam_marker: (4, 4) marker pose in the camera frame (OpenCV axes), the IPPE solution with
            the lower reprojection error; translation in [m].
        T_cam_marker_alt: (4, 4) IPPE's other solution (the mirror-tilt ambiguity of a planar
            square), kept so that fusion can pick it when it agrees better with other markers.
        reprojection_px: RMS corner reprojection error of ``T_cam_marker`` in [px].
        ambiguity: Ratio of the two IPPE solutions' reprojection errors (best / other, in [0, 1]);
            near 1 means the pose is ambiguous (small or fronto-parallel marker).
        side_px: Apparent size: the square root of the corner quadrilateral's area in [px].
        view_angle: Angle [rad] between the marker's normal and the ray to the camera; near
            pi/2 is a grazing view, where the pose from four corners is least reliable.
    """

    id: int
    corners_px: np.ndarray = field(repr=False)
    T_cam_marker: np.ndarray = field(repr=False)
    T_cam_marker_alt: np.ndarray = field(repr=False)
    reprojection_px: float
    ambiguity: float
    side_px: float
    view_angle: float


def marker_object_points(size: float) -> np.ndarray:
    """(4, 3) corners [m] of a square marker of side ``size`` in its own frame, ArUco order."""
    h = 0.5 * size
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def make_detector(layout: MarkerLayout) -> cv2.aruco.ArucoDetector:
    """An ArUco detector for the layout's dictionary with subpixel corner refinement.

    Subpixel corners matter: at the home view a 5 cm marker spans ~40 px, and integer corners
    alone cost about a degree of marker tilt.
    """
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = 4
    params.cornerRefinementMinAccuracy = 0.01
    params.cornerRefinementMaxIterations = 50
    return cv2.aruco.ArucoDetector(layout.aruco_dictionary(), params)


def detect_markers(
    image: np.ndarray,
    layout: MarkerLayout,
    intrinsics: Intrinsics,
    *,
    detector: cv2.aruco.ArucoDetector | None = None,
) -> list[MarkerDetection]:
    """Find the layout's markers in an image and estimate each one's pose.

    Markers whose id is not in the layout are ignored (another dictionary's or a stray print).

    Args:
        image: (H, W, 3) uint8 RGB or (H, W) grayscale image.
        layout: The markers that may be seen (dictionary, size, ids).
        intrinsics: The camera's intrinsics, with distortion for real cameras.
        detector: A detector to reuse; by default :func:`make_detector`.

    Returns:
        The detections, in id order; empty when no marker is found.
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    detector = detector if detector is not None else make_detector(layout)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return []
    known = {m.id for m in layout.markers}
    object_points = marker_object_points(layout.size)
    K, dist = intrinsics.K, intrinsics.distortion
    detections = []
    for quad, marker_id in zip(corners, ids.ravel()):
        if int(marker_id) not in known:
            continue
        quad = quad.reshape(4, 2).astype(float)
        n, rvecs, tvecs, errors = cv2.solvePnPGeneric(object_points, quad, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if n == 0:
            continue
        errors = np.asarray(errors, dtype=float).ravel()
        order = np.argsort(errors)
        poses = [transform_from_rvec(rvecs[i], tvecs[i]) for i in order]
        T_best = poses[0]
        T_alt = poses[1] if len(poses) > 1 else poses[0]
        err_alt = errors[order[1]] if len(order) > 1 else np.inf
        ray = T_best[:3, 3] / np.linalg.norm(T_best[:3, 3])
        view_angle = float(np.arccos(np.clip(-ray @ T_best[:3, 2], -1.0, 1.0)))
        detections.append(
            MarkerDetection(
                id=int(marker_id),
                corners_px=quad,
                T_cam_marker=T_best,
                T_cam_marker_alt=T_alt,
                reprojection_px=float(errors[order[0]]),
                ambiguity=float(errors[order[0]] / err_alt) if err_alt > 0 else 1.0,
                side_px=float(np.sqrt(abs(cv2.contourArea(quad.astype(np.float32))))),
                view_angle=view_angle,
            )
        )
    return sorted(detections, key=lambda d: d.id)


def transform_from_rvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """(4, 4) transform of an OpenCV rotation vector (3,) [rad] and translation (3,) [m]."""
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3))
    return make_transform(R, np.asarray(tvec, dtype=float).reshape(3))
