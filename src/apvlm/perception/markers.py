"""ArUco markers: the table's marker layout and the marker images.

The layout says where each marker lies in the base frame; the simulator prints these markers on
the table, and the Enhanced Observation detects them to recover the camera pose. A marker's frame
follows OpenCV's ArUco convention: origin at the marker centre, x towards the marker image's
right edge, y towards its top edge, z out of the marker. The default layout has nine 5 cm
markers (DICT_4X4_50, ids 0-8) lying flat on the table with their top edge towards base +y, on a
3 x 3 lattice over the workspace footprint; id 0 lies at the workspace origin (-0.3, 0.1, 0) and
is the grid's reference marker, as in the paper.

Detection (:func:`detect_markers`: ArUco detector with subpixel corners, one IPPE_SQUARE pose
per marker) and fusion (:func:`estimate_camera_pose`: a consensus over the per-marker
hypotheses scored by corner reprojection, refined over all inlier corners) recover
``T_cam_base`` from one image. :func:`load_layout` reads a real table's layout from TOML or JSON.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from apvlm.perception.camera import Intrinsics
from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import euler_xyz_to_matrix, invert_transform, make_transform, rotation_angle

__all__ = [
    "Marker",
    "MarkerLayout",
    "default_layout",
    "marker_image",
    "card_size",
    "WORKSPACE_ORIGIN",
    "MarkerLayoutError",
    "load_layout",
    "layout_from_dict",
    "MarkerDetection",
    "marker_object_points",
    "make_detector",
    "detect_markers",
    "CameraPoseEstimate",
    "estimate_camera_pose",
]

# The paper's workspace origin in the base frame [m].
WORKSPACE_ORIGIN = (-0.3, 0.1, 0.0)


@dataclass(frozen=True)
class Marker:
    """One square marker.

    Attributes:
        id: Marker id in the layout's dictionary.
        T_base_marker: (4, 4) marker pose in the base frame, ArUco axes.
    """

    id: int
    T_base_marker: np.ndarray = field(repr=False)

    @property
    def position(self) -> np.ndarray:
        """Marker centre (3,) in [m], base frame."""
        return self.T_base_marker[:3, 3]


@dataclass(frozen=True)
class MarkerLayout:
    """A set of markers of one dictionary and one size.

    Attributes:
        markers: The markers, in id order.
        size: Side length of the black square in [m] (what OpenCV calls the marker length).
        dictionary: Name of an OpenCV predefined dictionary, e.g. ``"DICT_4X4_50"``.
        reference_id: The marker the grid is anchored on.
    """

    markers: tuple[Marker, ...]
    size: float = 0.05
    dictionary: str = "DICT_4X4_50"
    reference_id: int = 0

    def by_id(self, marker_id: int) -> Marker:
        """The marker with this id; KeyError when the layout has none."""
        for marker in self.markers:
            if marker.id == marker_id:
                return marker
        raise KeyError(f"marker id {marker_id} is not in the layout (ids: {[m.id for m in self.markers]})")

    @property
    def reference(self) -> Marker:
        """The grid's reference marker."""
        return self.by_id(self.reference_id)

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        """The OpenCV dictionary object."""
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))


def default_layout() -> MarkerLayout:
    """The nine table markers of the simulated set-up (see the module docs)."""
    x0, y0, _ = WORKSPACE_ORIGIN
    positions = [(x0 + 0.3 * i, y0 + 0.3 * j) for j in range(3) for i in range(3)]
    markers = tuple(
        Marker(id=k, T_base_marker=make_transform(np.eye(3), [x, y, 0.0])) for k, (x, y) in enumerate(positions)
    )
    return MarkerLayout(markers=markers)


def marker_image(layout: MarkerLayout, marker_id: int, *, cell_px: int = 16, margin_cells: int = 1) -> np.ndarray:
    """Grayscale image (uint8) of a printed marker: the ArUco pattern on a white card.

    The black square (pattern plus its one-cell black border) spans ``layout.size``; the white
    quiet zone of ``margin_cells`` cells around it is part of the card.
    """
    dictionary = layout.aruco_dictionary()
    cells = dictionary.markerSize + 2
    pattern = cv2.aruco.generateImageMarker(dictionary, marker_id, cells * cell_px, borderBits=1)
    side = (cells + 2 * margin_cells) * cell_px
    card = np.full((side, side), 255, dtype=np.uint8)
    m = margin_cells * cell_px
    card[m : m + pattern.shape[0], m : m + pattern.shape[1]] = pattern
    return card


def card_size(layout: MarkerLayout, *, margin_cells: int = 1) -> float:
    """Side length [m] of the white card a marker is printed on (see :func:`marker_image`)."""
    cells = layout.aruco_dictionary().markerSize + 2
    return layout.size * (cells + 2 * margin_cells) / cells


# -- layout files -------------------------------------------------------------------------------


class MarkerLayoutError(ApvlmError):
    """A marker layout file is invalid; the message names the file, the field and the reason."""


def load_layout(path: str | Path) -> MarkerLayout:
    """Read a marker layout for a real table from a TOML or JSON file.

    The file holds ``dictionary`` (an OpenCV predefined dictionary name, default
    ``"DICT_4X4_50"``), ``size`` (black-square side [m], default 0.05), ``reference_id`` (the grid's
    anchor, default the first marker) and a list ``markers`` of tables with ``id``, ``pos``
    (or ``position``: the marker centre [m] in the base frame) and optional ``euler_deg``
    (extrinsic xyz [deg] of the marker frame, ArUco axes, in the base frame; default flat with
    its top edge towards base +y)::

        dictionary = "DICT_4X4_50"
        size = 0.05
        reference_id = 0
        [[markers]]
        id = 0
        pos = [-0.3, 0.1, 0.0]

    Raises:
        MarkerLayoutError: The file is missing, unparseable, or a field is invalid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MarkerLayoutError(f"{path}: cannot read the marker layout ({exc.strerror})") from exc
    try:
        raw = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise MarkerLayoutError(f"{path}: not valid {kind}: {exc}") from exc
    return layout_from_dict(raw, source=str(path))


def layout_from_dict(raw: object, *, source: str = "<layout>") -> MarkerLayout:
    """Validate a parsed layout document (see :func:`load_layout`) into a :class:`MarkerLayout`."""

    def fail(field_name: str, reason: str) -> MarkerLayoutError:
        return MarkerLayoutError(f"{source}: field '{field_name}': {reason}")

    if not isinstance(raw, dict):
        raise MarkerLayoutError(f"{source}: expected a table of fields, got {type(raw).__name__}")
    unknown = set(raw) - {"dictionary", "size", "reference_id", "markers"}
    if unknown:
        raise fail(sorted(unknown)[0], "unknown field (expected dictionary, size, reference_id, markers)")
    dictionary = raw.get("dictionary", "DICT_4X4_50")
    if not isinstance(dictionary, str) or not dictionary.startswith("DICT_") or not hasattr(cv2.aruco, dictionary):
        raise fail("dictionary", f"{dictionary!r} is not an OpenCV predefined dictionary such as 'DICT_4X4_50'")
    size = raw.get("size", 0.05)
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not 0.0 < size < 2.0:
        raise fail("size", f"expected the marker side in metres (0 < size < 2), got {size!r}")
    entries = raw.get("markers")
    if not isinstance(entries, list) or not entries:
        raise fail("markers", "expected a non-empty list of markers with id and pos")
    n_ids = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)).bytesList.shape[0]
    markers: list[Marker] = []
    for k, entry in enumerate(entries):
        where = f"markers[{k}]"
        if not isinstance(entry, dict):
            raise fail(where, "expected a table with id, pos and optional euler_deg")
        extra = set(entry) - {"id", "pos", "position", "euler_deg"}
        if extra:
            raise fail(f"{where}.{sorted(extra)[0]}", "unknown field (expected id, pos, euler_deg)")
        marker_id = entry.get("id")
        if isinstance(marker_id, bool) or not isinstance(marker_id, int) or not 0 <= marker_id < n_ids:
            raise fail(f"{where}.id", f"expected an integer id in [0, {n_ids}) for {dictionary}, got {marker_id!r}")
        if any(m.id == marker_id for m in markers):
            raise fail(f"{where}.id", f"id {marker_id} appears twice")
        if "pos" in entry and "position" in entry:
            raise fail(f"{where}.pos", "give pos or position, not both")
        pos = _vector3(entry.get("pos", entry.get("position")), fail, f"{where}.pos")
        euler = _vector3(entry.get("euler_deg", [0.0, 0.0, 0.0]), fail, f"{where}.euler_deg")
        R = euler_xyz_to_matrix(np.deg2rad(euler))
        markers.append(Marker(id=marker_id, T_base_marker=make_transform(R, pos)))
    markers.sort(key=lambda m: m.id)
    reference_id = raw.get("reference_id", entries[0]["id"])
    if not any(m.id == reference_id for m in markers):
        raise fail("reference_id", f"{reference_id!r} is not one of the marker ids {[m.id for m in markers]}")
    return MarkerLayout(markers=tuple(markers), size=float(size), dictionary=dictionary, reference_id=reference_id)


def _vector3(value: object, fail, field_name: str) -> np.ndarray:
    ok = isinstance(value, (list, tuple)) and len(value) == 3
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)
    if not ok:
        raise fail(field_name, f"expected three finite numbers, got {value!r}")
    return np.asarray(value, dtype=float)


# -- detection and per-marker pose --------------------------------------------------------------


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
        n, rvecs, tvecs, errors = cv2.solvePnPGeneric(
            object_points, quad, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        if n == 0:
            continue
        errors = np.asarray(errors, dtype=float).ravel()
        order = np.argsort(errors)
        poses = [_transform_from_rvec(rvecs[i], tvecs[i]) for i in order]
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


def _transform_from_rvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3))
    return make_transform(R, np.asarray(tvec, dtype=float).reshape(3))


# -- fusion into one camera pose ----------------------------------------------------------------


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
                T_cam_base, inliers, corners_base, intrinsics,
                prior=prior_T_cam_base, sigma_m=prior_sigma[0], sigma_rad=np.deg2rad(prior_sigma[1]),
                sigma_px=corner_sigma_px,
            )
        else:
            T_cam_base = _refine(T_cam_base, inliers, corners_base, intrinsics)
        tight = supporters(T_cam_base, inlier_px, inlier_fraction)
        if {d.id for d in tight} == {d.id for d in inliers} or not tight:
            break
        inliers = tight
    residuals = np.concatenate(
        [_project(corners_base[d.id], T_cam_base, intrinsics) - d.corners_px for d in inliers]
    )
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
    return _transform_from_rvec(rvec, tvec) @ T_cam_base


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
        return _transform_from_rvec(delta[:3], delta[3:]) @ T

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
