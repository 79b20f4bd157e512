"""Hand-eye calibration: where the wrist camera sits on the arm's flange, and its file.

The hand-eye transform ``T_flange_cam`` is the camera pose (OpenCV axes) in the arm *driver's*
flange frame, the frame :meth:`~apvlm.world.real.devices.Arm.flange_pose` reports (see
:mod:`apvlm.world.real.frames`); the real world reads it to turn camera targets into flange
targets and flange readings into camera poses.

It is found from views of the table's marker layout (the layout is the calibration board):
the arm is driven through a dozen or more camera poses (:func:`handeye_poses`, or poses the
user taught), and at each one the driver's flange pose ``T_base_flange`` and the board's pose in
the camera ``T_cam_board`` (:func:`board_pose`, one PnP over every visible marker) are recorded
(:func:`collect_handeye`). The board is fixed in the base frame, so for the true transform X
every pose gives the same ``T_base_board = T_base_flange @ X @ T_cam_board``;
:func:`solve_handeye` runs every OpenCV hand-eye method on the samples and keeps the one under
which those board poses agree best.

The hand-eye file is TOML (or JSON, by the suffix ``.json``), for example::

    T_flange_cam = [
      [0.0, -1.0, 0.0, 0.06],
      [1.0, 0.0, 0.0, 0.0],
      [0.0, 0.0, 1.0, 0.03],
      [0.0, 0.0, 0.0, 1.0],
    ]
    method = "park"             # the OpenCV method, or "manual" for a measured mount
    n_poses = 15                # poses the solution used
    consistency_mm = 0.4        # RMS spread of the board centre across poses [mm]
    consistency_deg = 0.05      # RMS spread of the board orientation across poses [deg]
    robot = "panda"             # the twin model
    driver = "franky"           # the arm driver whose flange frame T_flange_cam is in
    camera = "realsense"
    date = "2026-12-17T03:30:00+00:00"

Only ``T_flange_cam`` is required (metres; the last row 0 0 0 1; an orthonormal rotation).
"""

from __future__ import annotations

import json
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.files import write_atomic
from apvlm.core.geometry import look_at_rotation, make_transform, rot_z, rotation_angle
from apvlm.perception.camera import Intrinsics
from apvlm.perception.detection import detect_markers, marker_object_points, transform_from_rvec
from apvlm.perception.marker_layout import MarkerLayout
from apvlm.world.protocol import Motion, Observation

__all__ = [
    "HANDEYE_METHODS",
    "HandEye",
    "HandEyeError",
    "load_handeye",
    "write_handeye",
    "BoardPose",
    "board_pose",
    "board_centre",
    "MethodResult",
    "HandEyeSolution",
    "solve_handeye",
    "pose_spread",
    "handeye_poses",
    "load_poses",
    "write_poses",
    "FlangeWorld",
    "HandEyeSample",
    "SkippedPose",
    "HandEyeCollection",
    "collect_handeye",
    "now_iso",
]

# OpenCV's hand-eye methods by the names the file and the report use.
HANDEYE_METHODS: dict[str, int] = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


class HandEyeError(ConfigError):
    """A hand-eye file is invalid, or the samples cannot give a hand-eye transform; the message says why."""


# -- the file -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class HandEye:
    """A hand-eye transform and where it came from.

    Attributes:
        T_flange_cam: (4, 4) camera pose (OpenCV axes) in the driver's flange frame [m].
        method: How it was found: one of :data:`HANDEYE_METHODS` or ``manual``.
        n_poses: Number of poses the solution used (``None`` when not calibrated).
        consistency_mm: RMS spread [mm] of the board centre across the poses (see :func:`pose_spread`).
        consistency_deg: RMS spread [deg] of the board orientation across the poses.
        robot: The twin model (``panda``, ``ur5e``).
        driver: The arm driver whose flange frame this is (``franky``, ``ur``).
        camera: The camera (``realsense``, ``usb:0``, ``twin``).
        date: When it was calibrated, ISO 8601.
    """

    T_flange_cam: np.ndarray = field(repr=False)
    method: str = "manual"
    n_poses: int | None = None
    consistency_mm: float | None = None
    consistency_deg: float | None = None
    robot: str | None = None
    driver: str | None = None
    camera: str | None = None
    date: str | None = None


_STR_FIELDS = ("method", "robot", "driver", "camera", "date")
_FIELDS = ("T_flange_cam", "n_poses", "consistency_mm", "consistency_deg") + _STR_FIELDS


def load_handeye(path: str | Path) -> HandEye:
    """Read a hand-eye file (TOML, or JSON by its suffix; see the module docs).

    Raises:
        HandEyeError: The file is missing or unparseable, or a field is missing or invalid
            (the message names the file and the field).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise HandEyeError(f"{path}: cannot read the hand-eye file ({exc.strerror})") from exc
    is_json = path.suffix.lower() == ".json"
    try:
        raw = json.loads(text) if is_json else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise HandEyeError(f"{path}: not valid {'JSON' if is_json else 'TOML'}: {exc}") from exc
    return handeye_from_dict(raw, source=str(path))


def handeye_from_dict(raw: object, *, source: str = "<hand-eye>") -> HandEye:
    """Validate a parsed hand-eye document (see :func:`load_handeye`) into a :class:`HandEye`."""

    def fail(name: str, reason: str) -> HandEyeError:
        return HandEyeError(f"{source}: field '{name}': {reason}")

    if not isinstance(raw, dict):
        raise HandEyeError(f"{source}: expected a table of fields, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(_FIELDS))
    if unknown:
        raise fail(unknown[0], f"unknown field (expected {', '.join(_FIELDS)})")
    if "T_flange_cam" not in raw:
        raise fail("T_flange_cam", "missing (the camera pose in the flange frame, 4 x 4 [m])")
    T = _transform(raw["T_flange_cam"], fail)
    for name in _STR_FIELDS:
        if name in raw and not isinstance(raw[name], str):
            raise fail(name, f"expected a string, got {raw[name]!r}")
    method = raw.get("method", "manual")
    if method not in (*HANDEYE_METHODS, "manual"):
        raise fail("method", f"{method!r} is not one of {', '.join((*HANDEYE_METHODS, 'manual'))}")
    n_poses = raw.get("n_poses")
    if n_poses is not None and (isinstance(n_poses, bool) or not isinstance(n_poses, int) or n_poses < 0):
        raise fail("n_poses", f"expected a non-negative integer, got {n_poses!r}")
    spreads = {}
    for name in ("consistency_mm", "consistency_deg"):
        value = raw.get(name)
        ok = value is None or (
            isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and value >= 0
        )
        if not ok:
            raise fail(name, f"expected a non-negative number, got {value!r}")
        spreads[name] = None if value is None else float(value)
    if "date" in raw:
        try:
            datetime.fromisoformat(raw["date"])
        except ValueError:
            raise fail("date", f"expected an ISO 8601 date, got {raw['date']!r}") from None
    return HandEye(
        T_flange_cam=T,
        method=method,
        n_poses=n_poses,
        consistency_mm=spreads["consistency_mm"],
        consistency_deg=spreads["consistency_deg"],
        robot=raw.get("robot"),
        driver=raw.get("driver"),
        camera=raw.get("camera"),
        date=raw.get("date"),
    )


def _transform(
    value: object, fail: Callable[[str, str], HandEyeError], *, max_translation: float | None = 1.0
) -> np.ndarray:
    name = "T_flange_cam"
    try:
        T = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise fail(name, "expected 4 rows of 4 numbers") from None
    if T.shape != (4, 4) or isinstance(value, (str, bytes)):
        raise fail(name, f"expected 4 rows of 4 numbers, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise fail(name, "contains a non-finite number")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise fail(name, f"the last row must be 0 0 0 1, got {T[3].tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise fail(name, "the rotation (upper-left 3 x 3) is not orthonormal with determinant +1")
    if max_translation is not None and np.linalg.norm(T[:3, 3]) > max_translation:
        raise fail(name, f"the camera is {np.linalg.norm(T[:3, 3]):.2f} m from the flange; translations are in metres")
    return T


def write_handeye(path: str | Path, handeye: HandEye) -> None:
    """Write ``handeye`` to ``path`` atomically: TOML, or JSON when the suffix is ``.json``."""
    path = Path(path)
    values: dict[str, object] = {"T_flange_cam": np.asarray(handeye.T_flange_cam, dtype=float).tolist()}
    for name in _FIELDS[1:]:
        value = getattr(handeye, name)
        if value is not None:
            values[name] = value
    if path.suffix.lower() == ".json":
        text = json.dumps(values, indent=2) + "\n"
    else:
        rows = ",\n".join("  [" + ", ".join(repr(float(v)) for v in row) + "]" for row in values.pop("T_flange_cam"))  # type: ignore[attr-defined]
        lines = ["# apvlm hand-eye calibration: the camera pose (OpenCV axes) in the arm driver's flange frame [m]"]
        lines.append(f"T_flange_cam = [\n{rows},\n]")
        lines += [f"{name} = {json.dumps(value)}" for name, value in values.items()]
        text = "\n".join(lines) + "\n"
    write_atomic(path, text)


# -- the board in one image ---------------------------------------------------------------------


@dataclass(frozen=True)
class BoardPose:
    """The marker layout's pose in one image.

    Attributes:
        T_cam_board: (4, 4) the layout's frame (the base frame of its marker poses) in the camera.
        n_markers: Markers used.
        reprojection_px: RMS corner reprojection error [px].
    """

    T_cam_board: np.ndarray = field(repr=False)
    n_markers: int
    reprojection_px: float


def board_pose(
    rgb: np.ndarray, layout: MarkerLayout, intrinsics: Intrinsics, *, min_markers: int = 2
) -> BoardPose | None:
    """The pose of the whole marker layout from one image: one PnP over every visible marker.

    Every detected layout marker's four corners are matched to their layout positions and
    solved together (SQPnP, then Levenberg-Marquardt), so the pose rests on the widest spread
    of points the image holds, unlike any single marker's pose.

    Args:
        rgb: (H, W, 3) uint8 RGB image.
        layout: The board: the markers and where they lie in its frame.
        intrinsics: The camera's intrinsics (with distortion).
        min_markers: Fewest markers accepted (one marker's pose is ambiguous in tilt).

    Returns:
        The pose, or ``None`` when fewer than ``min_markers`` layout markers are seen.
    """
    detections = detect_markers(rgb, layout, intrinsics)
    if len(detections) < max(1, min_markers):
        return None
    corners = marker_object_points(layout.size)
    object_points = np.concatenate(
        [
            corners @ layout.by_id(d.id).T_base_marker[:3, :3].T + layout.by_id(d.id).T_base_marker[:3, 3]
            for d in detections
        ]
    )
    image_points = np.concatenate([d.corners_px for d in detections])
    K, dist = intrinsics.K, intrinsics.distortion
    ok, rvec, tvec = cv2.solvePnP(object_points, image_points, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(object_points, image_points, K, dist, rvec, tvec)
    uv, _ = cv2.projectPoints(object_points, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((uv.reshape(-1, 2) - image_points) ** 2, axis=1))))
    return BoardPose(T_cam_board=transform_from_rvec(rvec, tvec), n_markers=len(detections), reprojection_px=rms)


def board_centre(layout: MarkerLayout) -> np.ndarray:
    """(3,) the centroid of the layout's markers in its frame [m]: where the spreads are measured."""
    return np.mean([m.position for m in layout.markers], axis=0)


# -- solving ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MethodResult:
    """One OpenCV hand-eye method's solution and how consistent the samples are under it.

    Attributes:
        method: Name in :data:`HANDEYE_METHODS`.
        T_flange_cam: (4, 4) its solution, or ``None`` when the method failed.
        translation_mm: RMS spread [mm] of the board centre in the base frame (see :func:`pose_spread`).
        rotation_deg: RMS spread [deg] of the board orientation.
        max_translation_mm: Largest distance [mm] of one pose's board centre from the mean.
        max_rotation_deg: Largest angle [deg] of one pose's board orientation from the mean.
        error: Why the method failed, else ``None``.
    """

    method: str
    T_flange_cam: np.ndarray | None = field(repr=False)
    translation_mm: float = float("inf")
    rotation_deg: float = float("inf")
    max_translation_mm: float = float("inf")
    max_rotation_deg: float = float("inf")
    error: str | None = None

    def score(self, lever_m: float) -> float:
        """Translation spread plus the rotation spread as the motion [mm] of a point ``lever_m`` away."""
        return self.translation_mm + 1000.0 * lever_m * np.deg2rad(self.rotation_deg)


@dataclass(frozen=True)
class HandEyeSolution:
    """Every method's result and the chosen one.

    Attributes:
        method: The chosen (most consistent) method.
        T_flange_cam: (4, 4) its solution.
        T_base_board: (4, 4) the mean board pose in the base frame under it; for the table's
            layout (whose frame is the base frame) this is the identity up to the layout's and
            the kinematics' errors.
        results: Every method's result, in :data:`HANDEYE_METHODS` order.
        n_poses: Poses used.
    """

    method: str
    T_flange_cam: np.ndarray = field(repr=False)
    T_base_board: np.ndarray = field(repr=False)
    results: tuple[MethodResult, ...]
    n_poses: int

    @property
    def chosen(self) -> MethodResult:
        """The chosen method's result."""
        return next(r for r in self.results if r.method == self.method)


def _mean_rotation(Rs: np.ndarray) -> np.ndarray:
    """The chordal L2 mean of rotations (N, 3, 3): the rotation nearest their sum."""
    U, _, Vt = np.linalg.svd(Rs.sum(axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def pose_spread(
    T_list: Sequence[np.ndarray], centre: np.ndarray | None = None
) -> tuple[float, float, float, float, np.ndarray]:
    """How far a set of poses (each (4, 4)) of one rigid object are from agreeing.

    The translation spread is measured at ``centre`` (3,) in the object's frame (default its
    origin): the RMS, over the poses, of the distance of that point from its mean position. The
    rotation spread is the RMS angle of each orientation from their chordal mean rotation.

    Returns:
        ``(rms_mm, rms_deg, max_mm, max_deg, T_mean)``: RMS and largest translation spread
        [mm], RMS and largest rotation spread [deg], and the mean pose (4, 4) (its translation
        is the object's origin under the mean rotation, placed so ``centre`` is at its mean).
    """
    Ts = np.asarray(T_list, dtype=float)
    c = np.zeros(3) if centre is None else np.asarray(centre, dtype=float)
    points = Ts[:, :3, :3] @ c + Ts[:, :3, 3]
    mean_point = points.mean(axis=0)
    distances = np.linalg.norm(points - mean_point, axis=1)
    R_mean = _mean_rotation(Ts[:, :3, :3])
    angles = np.array([rotation_angle(R_mean, R) for R in Ts[:, :3, :3]])
    T_mean = make_transform(R_mean, mean_point - R_mean @ c)
    return (
        1000.0 * float(np.sqrt(np.mean(distances**2))),
        float(np.rad2deg(np.sqrt(np.mean(angles**2)))),
        1000.0 * float(distances.max()),
        float(np.rad2deg(angles.max())),
        T_mean,
    )


def solve_handeye(
    T_base_flange_list: Sequence[np.ndarray],
    T_cam_board_list: Sequence[np.ndarray],
    *,
    centre: np.ndarray | None = None,
    lever_m: float = 0.25,
) -> HandEyeSolution:
    """The flange-to-camera transform from paired flange and board poses, by the most consistent method.

    Every method of :data:`HANDEYE_METHODS` (``cv2.calibrateHandEye``) is run. Under each
    solution X every pose i gives the board's pose in the base frame,
    ``T_base_board_i = T_base_flange_i @ X @ T_cam_board_i``, which for the true X (and exact
    readings) is the same for all poses. The consistency of a method is the spread of those
    board poses (:func:`pose_spread` at ``centre``): the RMS distance [mm] of the board centre
    from its mean position and the RMS angle [deg] of the board's orientation from the mean
    orientation. The chosen method has the least ``translation_mm + lever_m * rotation`` (the
    rotation spread as the motion of a point ``lever_m`` from the centre, so 1 deg counts as
    4.4 mm at the default 0.25 m, about the half-size of the table's layout).

    Args:
        T_base_flange_list: (4, 4) flange poses in the base frame, one per pose.
        T_cam_board_list: (4, 4) board poses in the camera frame, one per pose.
        centre: (3,) where on the board the translation spread is measured [m, board frame];
            default the board frame's origin (give :func:`board_centre`).
        lever_m: Weighs the rotation spread against the translation spread in the choice.

    Raises:
        HandEyeError: Fewer than three poses, mismatched lists, or every method failed.
    """
    A = [np.asarray(T, dtype=float) for T in T_base_flange_list]
    B = [np.asarray(T, dtype=float) for T in T_cam_board_list]
    if len(A) != len(B):
        raise HandEyeError(f"{len(A)} flange poses but {len(B)} board poses; they come in pairs")
    if len(A) < 3:
        raise HandEyeError(f"hand-eye calibration needs at least 3 poses with the board in view, got {len(A)}")
    results = []
    for name, flag in HANDEYE_METHODS.items():
        try:
            R, t = cv2.calibrateHandEye(
                [T[:3, :3] for T in A],
                [T[:3, 3] for T in A],
                [T[:3, :3] for T in B],
                [T[:3, 3] for T in B],
                method=flag,
            )
        except cv2.error as exc:
            results.append(MethodResult(name, None, error=str(exc).strip().splitlines()[-1]))
            continue
        X = make_transform(np.asarray(R, dtype=float), np.asarray(t, dtype=float).ravel())
        if not np.all(np.isfinite(X)) or abs(np.linalg.det(X[:3, :3]) - 1.0) > 1e-3:
            results.append(MethodResult(name, None, error="no finite rotation (degenerate poses)"))
            continue
        X[:3, :3] = _mean_rotation(X[None, :3, :3])  # re-orthonormalise
        rms_mm, rms_deg, max_mm, max_deg, _ = pose_spread([a @ X @ b for a, b in zip(A, B)], centre)
        results.append(MethodResult(name, X, rms_mm, rms_deg, max_mm, max_deg))
    solved = [r for r in results if r.T_flange_cam is not None]
    if not solved:
        raise HandEyeError("every hand-eye method failed: " + "; ".join(f"{r.method}: {r.error}" for r in results))
    best = min(solved, key=lambda r: r.score(lever_m))
    assert best.T_flange_cam is not None
    X = best.T_flange_cam
    *_, T_base_board = pose_spread([a @ X @ b for a, b in zip(A, B)], centre)
    return HandEyeSolution(best.method, X, T_base_board, tuple(results), len(A))


# -- poses --------------------------------------------------------------------------------------


def handeye_poses(
    n: int = 15,
    *,
    centre: Sequence[float] | np.ndarray,
    distance: float = 0.6,
    tilt_deg: tuple[float, float] = (12.0, 32.0),
    roll_deg: float = 90.0,
    azimuth_deg: tuple[float, float] = (-180.0, 180.0),
    up: Sequence[float] = (0.0, 1.0, 0.0),
) -> list[np.ndarray]:
    """Camera targets (each (4, 4), OpenCV axes, base frame) above a board, for hand-eye calibration.

    The cameras lie on a spherical cap of radius ``distance`` about ``centre``, spread over the
    azimuths ``azimuth_deg`` (about base z from base +x) by the golden ratio and on three rings
    of ``tilt_deg`` (the angle of the view from the vertical: its two ends and their middle),
    each looking at ``centre`` with the image top towards ``up`` and then rolled about its
    optical axis by up to ``roll_deg`` either way. Hand-eye calibration needs rotations
    between poses about several non-parallel axes, and large ones: its translation error is
    the board poses' error over about twice the sine of half the angles between poses. The
    tilts in every direction give horizontal axes, the rolls the (near) vertical one; rolls
    cost little reach (the last joint), so they are large. Restrict the azimuths to the side of
    the board facing the robot when the far side is out of reach (the app does, see
    :func:`apvlm.app.calibrate.calibrate_handeye`).

    Taught poses need no generator: :func:`collect_handeye` takes any list of targets (see
    :func:`load_poses`).

    Args:
        n: Number of poses (12 to 20 is usual).
        centre: (3,) the board's centre [m, base frame] (e.g. :func:`board_centre` of the table's layout).
        distance: Camera distance from ``centre`` [m].
        tilt_deg: Smallest and largest angle of the view from the vertical [deg].
        roll_deg: Largest roll about the optical axis [deg].
        azimuth_deg: Range of the cameras' azimuths about ``centre`` [deg], from base +x towards +y.
        up: The base direction that appears at the top of the image before rolling.
    """
    if n < 3:
        raise HandEyeError(f"hand-eye calibration needs at least 3 poses, got {n}")
    c = np.asarray(centre, dtype=float)
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    lo, hi = np.deg2rad(tilt_deg[0]), np.deg2rad(tilt_deg[1])
    az_lo, az_hi = np.deg2rad(azimuth_deg[0]), np.deg2rad(azimuth_deg[1])
    poses = []
    for k in range(n):
        azimuth = az_lo + (az_hi - az_lo) * ((0.5 + k * golden) % 1.0)
        frac = (k % 3) / 2.0  # three rings: lo, middle, hi
        tilt = lo + (hi - lo) * frac
        direction = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
        eye = c + distance * direction
        R = look_at_rotation(eye, c, up=np.asarray(up, dtype=float))
        roll = np.deg2rad(roll_deg) * np.cos(2.3 * k + 0.5)
        poses.append(make_transform(R @ rot_z(roll), eye))
    return poses


def load_poses(path: str | Path) -> list[np.ndarray]:
    """Taught camera targets from a TOML or JSON file: a list ``poses`` of 4 x 4 matrices [m, base frame].

    Raises:
        HandEyeError: The file cannot be read, or a pose is not a rigid transform.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        raw = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except OSError as exc:
        raise HandEyeError(f"{path}: cannot read the poses ({exc.strerror})") from exc
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise HandEyeError(f"{path}: not valid TOML or JSON: {exc}") from exc
    entries = raw.get("poses") if isinstance(raw, dict) else None
    if not isinstance(entries, list) or not entries:
        raise HandEyeError(f"{path}: field 'poses': expected a non-empty list of 4 x 4 matrices")
    poses = []
    for k, entry in enumerate(entries):

        def fail(_name: str, reason: str, k: int = k) -> HandEyeError:
            return HandEyeError(f"{path}: field 'poses[{k}]': {reason}")

        poses.append(_transform(entry, fail, max_translation=None))
    return poses


def write_poses(path: str | Path, poses: Sequence[np.ndarray]) -> None:
    """Write camera targets (each (4, 4) [m, base frame]) atomically in the format :func:`load_poses` reads.

    TOML, or JSON when the suffix is ``.json``.
    """
    path = Path(path)
    matrices = [np.asarray(T, dtype=float).tolist() for T in poses]
    if path.suffix.lower() == ".json":
        text = json.dumps({"poses": matrices}, indent=2) + "\n"
    else:
        blocks = [
            "  [\n" + "".join("    [" + ", ".join(repr(float(v)) for v in row) + "],\n" for row in T) + "  ],\n"
            for T in matrices
        ]
        header = "# apvlm taught hand-eye poses: camera poses (OpenCV axes) in the robot base frame [m]\n"
        text = header + "poses = [\n" + "".join(blocks) + "]\n"
    write_atomic(path, text)


# -- collecting samples -------------------------------------------------------------------------


class FlangeWorld(Protocol):
    """What hand-eye collection drives: a world that also reports the driver's flange pose.

    Attributes:
        markers: The marker layout (the board).
    """

    markers: MarkerLayout

    def move_camera(self, T_base_cam: np.ndarray) -> Motion:
        """As :meth:`apvlm.world.World.move_camera`."""
        ...

    def observe(self, *, depth: bool = False) -> Observation:
        """As :meth:`apvlm.world.World.observe`."""
        ...

    def flange_pose(self) -> np.ndarray:
        """The measured driver flange pose (4, 4) in the twin's base frame."""
        ...


@dataclass(frozen=True)
class HandEyeSample:
    """One pose's readings.

    Attributes:
        index: The pose's index in the list driven through.
        T_base_flange: (4, 4) the driver's flange pose, base frame.
        T_cam_board: (4, 4) the board's pose in the camera.
        n_markers: Markers the board pose used.
        reprojection_px: RMS corner reprojection error of the board pose [px].
    """

    index: int
    T_base_flange: np.ndarray = field(repr=False)
    T_cam_board: np.ndarray = field(repr=False)
    n_markers: int
    reprojection_px: float


@dataclass(frozen=True)
class SkippedPose:
    """A pose that gave no sample, and why (the world's refusal, no board in view, the arm moving)."""

    index: int
    reason: str


@dataclass(frozen=True)
class HandEyeCollection:
    """The samples of one pass through the poses, and the poses skipped."""

    samples: tuple[HandEyeSample, ...]
    skipped: tuple[SkippedPose, ...]


def collect_handeye(
    world: FlangeWorld,
    poses: Sequence[np.ndarray],
    *,
    settle_s: float = 0.5,
    min_markers: int = 2,
    still_mm: float = 0.5,
    still_deg: float = 0.05,
    on_pose: Callable[[int, HandEyeSample | SkippedPose], None] | None = None,
) -> HandEyeCollection:
    """Drive ``world`` through camera targets and record flange and board poses at each.

    At each target the camera is moved (a refused target is skipped with the world's reason),
    ``settle_s`` passes, and the flange pose is read before and after the image; a pose whose
    two readings differ by more than ``still_mm`` or ``still_deg`` is skipped (the arm was still
    moving), and so is one where fewer than ``min_markers`` markers are seen.

    The targets need only be roughly right: before calibration the world places the camera with
    a nominal mount, and the solution uses the measured flange poses, not the targets.

    Args:
        world: The world, with :meth:`FlangeWorld.flange_pose`.
        poses: Camera targets (4, 4), e.g. :func:`handeye_poses` or :func:`load_poses`.
        settle_s: Wait before each image [s] (vibration after the stop).
        min_markers: Fewest markers for a board pose.
        still_mm: Largest flange motion during the image [mm].
        still_deg: Largest flange rotation during the image [deg].
        on_pose: Called with each pose's index and its sample or skip, for progress.
    """
    samples: list[HandEyeSample] = []
    skipped: list[SkippedPose] = []

    def done(item: HandEyeSample | SkippedPose) -> None:
        (samples if isinstance(item, HandEyeSample) else skipped).append(item)  # type: ignore[arg-type]
        if on_pose is not None:
            on_pose(item.index, item)

    for index, T in enumerate(poses):
        motion = world.move_camera(np.asarray(T, dtype=float))
        if not motion.ok:
            done(SkippedPose(index, f"refused: {motion.reason}"))
            continue
        if settle_s > 0:
            time.sleep(settle_s)
        before = world.flange_pose()
        observation = world.observe()
        after = world.flange_pose()
        moved_mm = 1000.0 * float(np.linalg.norm(after[:3, 3] - before[:3, 3]))
        moved_deg = float(np.rad2deg(rotation_angle(before[:3, :3], after[:3, :3])))
        if moved_mm > still_mm or moved_deg > still_deg:
            done(SkippedPose(index, f"the arm moved during the image ({moved_mm:.2f} mm, {moved_deg:.3f} deg)"))
            continue
        found = board_pose(observation.rgb, world.markers, observation.intrinsics, min_markers=min_markers)
        if found is None:
            done(SkippedPose(index, f"fewer than {min_markers} markers in view"))
            continue
        done(HandEyeSample(index, after, found.T_cam_board, found.n_markers, found.reprojection_px))
    return HandEyeCollection(tuple(samples), tuple(skipped))


def now_iso() -> str:
    """The current UTC time, ISO 8601 to the second (for :attr:`HandEye.date`)."""
    return datetime.now(UTC).replace(microsecond=0).isoformat()
