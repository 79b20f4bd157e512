"""The camera pose fused from all markers of one image, checked against the kinematic prior.

Every detected marker proposes two hypotheses of ``T_cam_base`` (its two IPPE solutions composed
with its layout pose). :func:`estimate_camera_pose` picks the one most markers' corners agree
with (a consensus scored by corner reprojection), then refines it over all inlier corners,
weighed against the kinematic camera pose when one is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from apvlm.core.geometry import invert_transform, rotation_angle
from apvlm.perception.camera import Intrinsics
from apvlm.perception.detection import MarkerDetection, marker_object_points, transform_from_rvec
from apvlm.perception.marker_layout import MarkerLayout

__all__ = ["CameraPoseEstimate", "estimate_camera_pose"]


@dataclass(frozen=True)
class CameraPoseEstimate:
    """The camera pose fused from all consistent markers of one image.

    Attributes:
        T_cam_base: (4, 4) base frame in the camera frame (OpenCV axes), [m].
        inlier_ids: Markers used in the final fit.
        outlier_ids: Detected layout markers rejected as inconsistent with the others (or with
            the prior), e.g. a moved marker, a misdetection, or a grazing view's flipped pose.
        rms_px: RMS corner reprojection error of the inliers under ``T_cam_base`` [px].
    """

    T_cam_base: np.ndarray = field(repr=False)
    inlier_ids: tuple[int, ...]
    outlier_ids: tuple[int, ...]
    rms_px: float

    @property
    def T_base_cam(self) -> np.ndarray:
        """(4, 4) camera pose in the base frame."""
        return invert_transform(self.T_cam_base)


def estimate_camera_pose(
    detections: list[MarkerDetection],
    layout: MarkerLayout,
    intrinsics: Intrinsics,
    *,
    inlier_px: float = 2.0,
    inlier_fraction: float = 0.05,
    vote_px: float = 8.0,
    vote_fraction: float = 0.25,
    prior_T_cam_base: np.ndarray | None = None,
    prior_tolerance_m: float = 0.10,
    prior_tolerance_deg: float = 15.0,
    prior_sigma: tuple[float, float] | None = None,
    corner_sigma_px: float = 0.5,
) -> CameraPoseEstimate | None:
    """Fuse per-marker poses into one robust ``T_cam_base``.

    Every detection proposes two hypotheses of ``T_cam_base`` (its two IPPE solutions composed
    with the marker's layout pose). Hypotheses are scored in the image, not in pose space: a
    marker supports one when all four of its layout corners reproject within the vote
    tolerance ``max(vote_px, vote_fraction * side_px)`` of its detected corners. That is a
    RANSAC consensus over the finite set of hypotheses: a grazing-angle marker's poorly
    conditioned pose, or a marker that has moved, explains no other marker and is outvoted,
    while its corners still count when they agree with the winner (the corners of a grazing
    marker are fine; only the pose from those four corners alone is not). Ties go to the
    hypothesis whose supporters have the larger total apparent size, foreshortening included
    (big, frontal markers are the precise ones). The winner is refined by Levenberg-Marquardt
    over all supporting corners, then the inliers are re-selected with the tight tolerance
    ``max(inlier_px, inlier_fraction * side_px)`` and the fit repeated until the set is stable.
    The vote tolerance is loose because a one-marker hypothesis is off by a fraction of a
    degree, which is several pixels at the markers across the table.

    Args:
        detections: Output of :func:`detect_markers`.
        layout: Where the markers lie in the base frame.
        intrinsics: The camera's intrinsics.
        inlier_px: Minimum final corner tolerance [px].
        inlier_fraction: Final tolerance as a fraction of the marker's apparent side, so that
            large close-up markers are not rejected for sub-percent errors.
        vote_px: Minimum corner tolerance of the vote [px].
        vote_fraction: Vote tolerance as a fraction of the marker's apparent side.
        prior_T_cam_base: An expected pose (e.g. from the kinematics) or None. When given,
            hypotheses further than the tolerances from it are discarded before the vote, which
            resolves the single-marker IPPE ambiguity.
        prior_tolerance_m: Camera position tolerance of the prior [m].
        prior_tolerance_deg: Camera orientation tolerance of the prior [deg].
        prior_sigma: (position [m], orientation [deg]) standard deviation of the prior, or None.
            When given with a prior, the final fit is a weighted least squares of the corners'
            reprojection and the prior, so a single small marker (whose tilt is poorly
            observed: ~1.5 deg for a 40 px marker) leans on the kinematics, while several
            markers outweigh it. Use the hand-eye calibration's accuracy, e.g. (0.01, 1.0).
        corner_sigma_px: Standard deviation of a detected corner [px], weighing the corners
            against ``prior_sigma``.

    Returns:
        The estimate, or None when no detected marker is in the layout or every hypothesis
        contradicts the prior.
    """
    known = {m.id: m for m in layout.markers}
    detections = [d for d in detections if d.id in known]
    if not detections:
        return None
    object_points = marker_object_points(layout.size)
    # Layout corners in the base frame for each detection, (4, 3) each.
    corners_base = {d.id: _apply(known[d.id].T_base_marker, object_points) for d in detections}

    def supporters(T_cam_base: np.ndarray, px: float, fraction: float) -> list[MarkerDetection]:
        good = []
        for d in detections:
            uv = _project(corners_base[d.id], T_cam_base, intrinsics)
            if uv is not None and np.max(np.linalg.norm(uv - d.corners_px, axis=1)) <= max(px, fraction * d.side_px):
                good.append(d)
        return good

    best_T, best_support, best_score = None, [], (-1, -1.0)
    for d in detections:
        T_base_marker = known[d.id].T_base_marker
        for T_cam_marker in (d.T_cam_marker, d.T_cam_marker_alt):
            T_cam_base = T_cam_marker @ invert_transform(T_base_marker)
            if prior_T_cam_base is not None and not _near(
                T_cam_base, prior_T_cam_base, prior_tolerance_m, np.deg2rad(prior_tolerance_deg)
            ):
                continue
            support = supporters(T_cam_base, vote_px, vote_fraction)
            score = (len(support), sum(s.side_px * np.cos(s.view_angle) for s in support))
            if score > best_score:
                best_T, best_support, best_score = T_cam_base, support, score
    if best_T is None or not best_support:
        return None

    T_cam_base, inliers = best_T, best_support
    for _ in range(4):
        if prior_T_cam_base is not None and prior_sigma is not None:
            T_cam_base = _refine_with_prior(
                T_cam_base,
                inliers,
                corners_base,
                intrinsics,
                prior=prior_T_cam_base,
                sigma_m=prior_sigma[0],
                sigma_rad=np.deg2rad(prior_sigma[1]),
                sigma_px=corner_sigma_px,
            )
        else:
            T_cam_base = _refine(T_cam_base, inliers, corners_base, intrinsics)
        tight = supporters(T_cam_base, inlier_px, inlier_fraction)
        if {d.id for d in tight} == {d.id for d in inliers} or not tight:
            break
        inliers = tight
    residuals = np.concatenate([_project(corners_base[d.id], T_cam_base, intrinsics) - d.corners_px for d in inliers])
    inlier_ids = tuple(sorted(d.id for d in inliers))
    return CameraPoseEstimate(
        T_cam_base=T_cam_base,
        inlier_ids=inlier_ids,
        outlier_ids=tuple(sorted(d.id for d in detections if d.id not in inlier_ids)),
        rms_px=float(np.sqrt(np.mean(np.sum(residuals**2, axis=1)))),
    )


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def _project(points_base: np.ndarray, T_cam_base: np.ndarray, intrinsics: Intrinsics) -> np.ndarray | None:
    """(N, 2) pixels of base points, with distortion; None when any point is behind the camera."""
    p_cam = _apply(T_cam_base, points_base)
    if np.any(p_cam[:, 2] <= 1e-6):
        return None
    rvec, _ = cv2.Rodrigues(T_cam_base[:3, :3])
    uv, _ = cv2.projectPoints(points_base, rvec, T_cam_base[:3, 3], intrinsics.K, intrinsics.distortion)
    return uv.reshape(-1, 2)


def _near(T_a: np.ndarray, T_b: np.ndarray, tol_m: float, tol_rad: float) -> bool:
    # Compare camera positions in the base frame: T_cam_base translations mix in the rotation.
    p_a = invert_transform(T_a)[:3, 3]
    p_b = invert_transform(T_b)[:3, 3]
    return bool(np.linalg.norm(p_a - p_b) <= tol_m and rotation_angle(T_a[:3, :3], T_b[:3, :3]) <= tol_rad)


def _refine(
    T_cam_base: np.ndarray,
    support: list[MarkerDetection],
    corners_base: dict[int, np.ndarray],
    intrinsics: Intrinsics,
) -> np.ndarray:
    # Refine a small correction D in the camera frame (T = D @ T_cam_base) starting from the
    # identity: Levenberg-Marquardt on a Rodrigues vector near a half turn (common for cameras
    # looking down) diverges, while a start at zero rotation is well conditioned.
    points_cam0 = _apply(T_cam_base, np.concatenate([corners_base[d.id] for d in support]))
    image_points = np.concatenate([d.corners_px for d in support])
    rvec, tvec = cv2.solvePnPRefineLM(
        points_cam0, image_points, intrinsics.K, intrinsics.distortion, np.zeros((3, 1)), np.zeros((3, 1))
    )
    return transform_from_rvec(rvec, tvec) @ T_cam_base


def _refine_with_prior(
    T_cam_base: np.ndarray,
    support: list[MarkerDetection],
    corners_base: dict[int, np.ndarray],
    intrinsics: Intrinsics,
    *,
    prior: np.ndarray,
    sigma_m: float,
    sigma_rad: float,
    sigma_px: float,
) -> np.ndarray:
    """Gauss-Newton on corner reprojection plus a Gaussian prior on the camera pose.

    The update is a small motion D of the camera frame (T = D @ T_cam_base), as in
    :func:`_refine`; the Jacobian is numerical (six parameters, a few dozen residuals).
    """
    points = np.concatenate([corners_base[d.id] for d in support])
    observed = np.concatenate([d.corners_px for d in support]).ravel()
    p_prior = invert_transform(prior)[:3, 3]

    def compose(delta: np.ndarray, T: np.ndarray) -> np.ndarray:
        return transform_from_rvec(delta[:3], delta[3:]) @ T

    def residuals(T: np.ndarray) -> np.ndarray:
        uv = _project(points, T, intrinsics)
        if uv is None:
            return np.full(len(observed) + 6, 1e6)
        rvec, _ = cv2.Rodrigues(T[:3, :3] @ prior[:3, :3].T)
        dp = invert_transform(T)[:3, 3] - p_prior
        return np.concatenate([(uv.ravel() - observed) / sigma_px, rvec.ravel() / sigma_rad, dp / sigma_m])

    T = T_cam_base
    eps = 1e-7
    for _ in range(10):
        r0 = residuals(T)
        J = np.empty((len(r0), 6))
        for k in range(6):
            step = np.zeros(6)
            step[k] = eps
            J[:, k] = (residuals(compose(step, T)) - r0) / eps
        delta = np.linalg.lstsq(J, -r0, rcond=None)[0]
        T = compose(delta, T)
        if np.linalg.norm(delta) < 1e-10:
            break
    return T
