"""The World conformance check, in the spirit of Gymnasium's ``check_env``: ``check_world(world)``.

Every world the agent may drive (the simulator, each real arm) is held to the same contract
(:class:`~apvlm.world.protocol.World`); a world that passes can be driven by every method.
The checks, in order, each named in the error when it fails:

- ``attributes``: intrinsics, marker layout, bounds and home pose of the right types; the home
  pose and the camera pose proper rigid transforms (orthonormal rotation, det +1, last row
  0 0 0 1).
- ``home``: :meth:`~World.go_home` succeeds and leaves the camera at ``T_base_home``.
- ``approach``: :meth:`~World.approach_path` returns finite (N, 3) positions that, when there
  are any, end at the home view's position, and does not move the camera.
- ``observation``: :meth:`~World.observe` returns an :class:`Observation` whose rgb is
  (H, W, 3) uint8 at the intrinsics' size, whose depth is ``None`` unless asked for and, when
  asked for, ``None`` or (H, W) floating point without negative values, and whose pose is rigid
  and equals ``world.T_base_cam``.
- ``frames``: at home, the corners of every detected marker of the layout, projected with the
  intrinsics and ``T_base_cam``, lie within ``marker_tolerance_px`` of OpenCV's ArUco detection
  in the rgb image (at least one marker must be seen). A pose in another camera convention
  (MuJoCo's -z forward, y up) or a wrong hand-eye calibration fails here.
- ``check without moving``: :meth:`~World.check_camera` answers a :class:`PlanCheck` for a
  reachable and an unsafe target and leaves the camera where it was.
- ``refusal``: :meth:`~World.move_camera` to a target outside the world's bounds returns
  ``Motion(ok=False, reason=...)`` with an empty path, raises nothing, and does not move.
- ``motion``: :meth:`~World.move_camera` to a reachable target (``probe_offset_m`` from home)
  arrives within ``pose_tolerance_m`` / ``pose_tolerance_deg`` and reports its path; then
  :meth:`~World.go_home` returns home.
- ``seed determinism`` (with ``factory``): two worlds made with the same seed give identical
  observations, at home and after the same motion.

The check moves the arm (by ``probe_offset_m``) and leaves it at home.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import invert_transform, rotation_angle
from apvlm.perception.camera import Intrinsics
from apvlm.perception.detection import detect_markers, marker_object_points
from apvlm.perception.marker_layout import MarkerLayout
from apvlm.world.protocol import Motion, Observation, PlanCheck, World

__all__ = ["WorldCheckError", "check_world"]


class WorldCheckError(ApvlmError):
    """A world breaks the World contract; the message names the failed check and what was wrong."""


def _fail(check: str, message: str) -> WorldCheckError:
    return WorldCheckError(f"world check {check!r} failed: {message}")


def _call(check: str, what: str, fn: Callable, *args):
    """Call ``fn``; an exception becomes a :class:`WorldCheckError` of ``check``."""
    try:
        return fn(*args)
    except WorldCheckError:
        raise
    except Exception as exc:  # any exception here breaks the contract: refusals are outcomes
        raise _fail(check, f"{what} raised {type(exc).__name__}: {exc}") from exc


def _rigid(check: str, what: str, T: object) -> np.ndarray:
    """``T`` as a (4, 4) float array, or a failure saying why it is not a rigid transform."""
    if not isinstance(T, np.ndarray) or T.shape != (4, 4):
        shape = getattr(T, "shape", type(T).__name__)
        raise _fail(check, f"{what} must be a (4, 4) numpy array, got {shape}")
    T = T.astype(float)
    if not np.all(np.isfinite(T)):
        raise _fail(check, f"{what} has non-finite entries")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise _fail(check, f"{what} has last row {T[3].tolist()}, not [0, 0, 0, 1]")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise _fail(check, f"{what} has a rotation that is not orthonormal with det +1 (det {np.linalg.det(R):.6f})")
    return T


def _near(T_a: np.ndarray, T_b: np.ndarray, *, tol_m: float, tol_deg: float) -> tuple[bool, str]:
    dist = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    angle = float(np.rad2deg(rotation_angle(T_a[:3, :3], T_b[:3, :3])))
    return dist <= tol_m and angle <= tol_deg, f"{1000 * dist:.1f} mm and {angle:.2f} deg apart"


def _pose(world: World, check: str) -> np.ndarray:
    return _rigid(check, "world.T_base_cam", _call(check, "world.T_base_cam", lambda: world.T_base_cam))


def _unmoved(world: World, before: np.ndarray, check: str, what: str) -> None:
    same, apart = _near(_pose(world, check), before, tol_m=1e-6, tol_deg=1e-4)
    if not same:
        raise _fail(check, f"the camera moved during {what} ({apart})")


def _check_attributes(world: World) -> None:
    check = "attributes"
    for name, kind in (("intrinsics", Intrinsics), ("markers", MarkerLayout)):
        value = getattr(world, name, None)
        if not isinstance(value, kind):
            raise _fail(check, f"world.{name} must be a {kind.__name__}, got {type(value).__name__}")
    if world.intrinsics.width < 1 or world.intrinsics.height < 1:
        raise _fail(check, f"the intrinsics' image size {world.intrinsics.width} x {world.intrinsics.height} is empty")
    if not callable(getattr(getattr(world, "bounds", None), "contains", None)):
        raise _fail(check, "world.bounds must have contains(point)")
    _rigid(check, "world.T_base_home", getattr(world, "T_base_home", None))
    _pose(world, check)


def _check_home(world: World, *, tol_m: float, tol_deg: float) -> None:
    check = "home"
    motion = _call(check, "go_home()", world.go_home)
    if not isinstance(motion, Motion):
        raise _fail(check, f"go_home() must return a Motion, got {type(motion).__name__}")
    if not motion.ok:
        raise _fail(check, f"go_home() was refused: {motion.reason}")
    near, apart = _near(
        _pose(world, check), _rigid(check, "world.T_base_home", world.T_base_home), tol_m=tol_m, tol_deg=tol_deg
    )
    if not near:
        raise _fail(check, f"after go_home() the camera and T_base_home are {apart}")


def _check_approach(world: World, *, tol_m: float) -> None:
    check = "approach"
    before = _pose(world, check)
    path = _call(check, "approach_path()", world.approach_path)
    if not isinstance(path, np.ndarray) or path.ndim != 2 or path.shape[1] != 3:
        raise _fail(check, f"approach_path() must return an (N, 3) numpy array, got {getattr(path, 'shape', path)}")
    if not np.all(np.isfinite(path)):
        raise _fail(check, "approach_path() has non-finite positions")
    if len(path):
        apart = float(np.linalg.norm(path[-1] - np.asarray(world.T_base_home)[:3, 3]))
        if apart > tol_m:
            raise _fail(check, f"approach_path() ends {apart * 1000:.1f} mm from the home view's position")
    _unmoved(world, before, check, "approach_path()")


def _check_observation(world: World) -> Observation:
    check = "observation"
    plain = _call(check, "observe()", world.observe)
    if isinstance(plain, Observation) and plain.depth is not None:
        raise _fail(check, "observe() must give depth None unless asked for (observe(depth=True))")
    obs = _call(check, "observe(depth=True)", lambda: world.observe(depth=True))
    if not isinstance(obs, Observation):
        raise _fail(check, f"observe() must return an Observation, got {type(obs).__name__}")
    K = world.intrinsics
    rgb = obs.rgb
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.shape != (K.height, K.width, 3):
        got = f"{getattr(rgb, 'shape', None)} {getattr(rgb, 'dtype', type(rgb).__name__)}"
        raise _fail(check, f"rgb must be ({K.height}, {K.width}, 3) uint8 to match the intrinsics, got {got}")
    if obs.depth is not None:
        depth = obs.depth
        if (
            not isinstance(depth, np.ndarray)
            or depth.shape != (K.height, K.width)
            or not np.issubdtype(depth.dtype, np.floating)
        ):
            got = f"{getattr(depth, 'shape', None)} {getattr(depth, 'dtype', type(depth).__name__)}"
            raise _fail(check, f"depth must be None or ({K.height}, {K.width}) floating point [m], got {got}")
        if np.any(depth < 0):  # NaN (no reading) compares False and is allowed
            raise _fail(check, f"depth has negative values (min {np.nanmin(depth):.3f} m)")
    if obs.intrinsics != K:
        raise _fail(check, "the observation's intrinsics differ from world.intrinsics")
    T = _rigid(check, "observe().T_base_cam", obs.T_base_cam)
    same, apart = _near(T, _pose(world, check), tol_m=1e-6, tol_deg=1e-4)
    if not same:
        raise _fail(check, f"observe().T_base_cam and world.T_base_cam are {apart}")
    return obs


def _check_frames(world: World, obs: Observation, *, tolerance_px: float) -> int:
    """The largest corner error over the markers seen must stay within ``tolerance_px``; returns how many."""
    check = "frames"
    layout, K = world.markers, world.intrinsics
    detections = detect_markers(obs.rgb, layout, K)
    if not detections:
        raise _fail(
            check,
            "no marker of the layout is detected in the home view, so the camera pose cannot be "
            "checked against the image",
        )
    T_cam_base = invert_transform(obs.T_base_cam)
    rvec, _ = cv2.Rodrigues(T_cam_base[:3, :3])
    corners_marker = np.c_[marker_object_points(layout.size), np.ones(4)]
    hint = "is T_base_cam in OpenCV axes (x right, y down, z forward) and are the intrinsics right?"
    for det in detections:
        corners_base = (layout.by_id(det.id).T_base_marker @ corners_marker.T).T[:, :3]
        z = corners_base @ T_cam_base[2, :3] + T_cam_base[2, 3]
        if np.any(z <= 0):
            raise _fail(
                check, f"marker {det.id} is detected in the image but lies behind the camera by T_base_cam; {hint}"
            )
        projected, _ = cv2.projectPoints(corners_base, rvec, T_cam_base[:3, 3], K.K, K.distortion)
        error = float(np.linalg.norm(projected.reshape(4, 2) - det.corners_px, axis=1).max())
        if error > tolerance_px:
            raise _fail(
                check,
                f"marker {det.id}'s corners projected with the intrinsics and T_base_cam are "
                f"{error:.1f} px from its ArUco detection (tolerance {tolerance_px} px); {hint}",
            )
    return len(detections)


def _plan_check(world: World, T: np.ndarray, what: str) -> PlanCheck:
    check = "check without moving"
    before = _pose(world, check)
    result = _call(check, f"check_camera({what})", world.check_camera, T)
    if not isinstance(result, PlanCheck):
        raise _fail(check, f"check_camera() must return a PlanCheck, got {type(result).__name__}")
    if not result.ok and not (isinstance(result.reason, str) and result.reason):
        raise _fail(check, f"check_camera({what}) refused without a reason")
    _unmoved(world, before, check, f"check_camera({what})")
    return result


def _outside_target(world: World) -> np.ndarray:
    """The home orientation at a point 0.5 m beyond every upper face of the bounds."""
    T = np.array(world.T_base_home, dtype=float)
    T[:3, 3] = np.asarray(world.bounds.hi, dtype=float) + 0.5
    return T


def _check_refusal(world: World, T_outside: np.ndarray) -> None:
    check = "refusal"
    before = _pose(world, check)
    motion = _call(check, "move_camera(a target outside the bounds)", world.move_camera, T_outside)
    if not isinstance(motion, Motion):
        raise _fail(check, f"move_camera() must return a Motion, got {type(motion).__name__}")
    if motion.ok:
        raise _fail(
            check,
            f"move_camera() accepted a target outside the world's bounds at {np.round(T_outside[:3, 3], 3).tolist()} m",
        )
    if not (isinstance(motion.reason, str) and motion.reason):
        raise _fail(check, "a refused motion must say why (Motion.reason)")
    if len(motion.camera_path) != 0:
        raise _fail(check, f"a refused motion must have an empty camera path, got {len(motion.camera_path)} points")
    _unmoved(world, before, check, "a refused move_camera()")


def _check_motion(world: World, T_target: np.ndarray, *, tol_m: float, tol_deg: float) -> None:
    check = "motion"
    motion = _call(check, "move_camera(a reachable target)", world.move_camera, T_target)
    if not isinstance(motion, Motion):
        raise _fail(check, f"move_camera() must return a Motion, got {type(motion).__name__}")
    if not motion.ok:
        raise _fail(check, f"check_camera() accepted the target but move_camera() refused it: {motion.reason}")
    near, apart = _near(_pose(world, check), T_target, tol_m=tol_m, tol_deg=tol_deg)
    if not near:
        raise _fail(check, f"after move_camera() the camera and the target are {apart}")
    path = np.asarray(motion.camera_path)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
        raise _fail(check, f"camera_path must be (N, 3) with N >= 1 after a motion, got {path.shape}")
    if np.linalg.norm(path[-1] - T_target[:3, 3]) > tol_m:
        raise _fail(check, "camera_path does not end at the target")
    if not (motion.length >= 0.0 and motion.duration >= 0.0):
        raise _fail(check, f"length and duration must not be negative, got {motion.length}, {motion.duration}")
    obs = _call(check, "observe() after a motion", world.observe)
    same, apart = _near(
        _rigid(check, "observe().T_base_cam", obs.T_base_cam), _pose(world, check), tol_m=1e-6, tol_deg=1e-4
    )
    if not same:
        raise _fail(check, f"after a motion, observe().T_base_cam and world.T_base_cam are {apart}")
    _check_home(world, tol_m=tol_m, tol_deg=tol_deg)


def _same_observation(a: Observation, b: Observation) -> str | None:
    """What differs between two observations, or None."""
    if not np.array_equal(a.rgb, b.rgb):
        return f"rgb differs in {int(np.count_nonzero(np.any(a.rgb != b.rgb, axis=-1)))} px"
    if a.depth is None or b.depth is None:
        if a.depth is not b.depth:
            return "one has depth and the other none"
    elif not np.array_equal(a.depth, b.depth, equal_nan=True):
        return "depth differs"
    if not np.array_equal(a.T_base_cam, b.T_base_cam):
        return "T_base_cam differs"
    if not np.array_equal(a.q, b.q):
        return "the joint configuration differs"
    return None


def _check_determinism(factory: Callable[[int], World], seed: int, T_target: np.ndarray) -> None:
    check = "seed determinism"
    worlds: list[World] = []
    try:
        for _ in range(2):  # built one by one, so a failing second build still closes the first
            worlds.append(_call(check, f"factory({seed})", factory, seed))
        for when, act in (("at home", None), ("after the same motion", T_target)):
            if act is not None:
                for w in worlds:
                    _call(check, "move_camera()", w.move_camera, act)
            a, b = (_call(check, "observe()", w.observe) for w in worlds)
            diff = _same_observation(a, b)
            if diff is not None:
                raise _fail(check, f"two worlds made with seed {seed} differ {when}: {diff}")
    finally:
        for w in worlds:
            w.close()


def check_world(
    world: World,
    *,
    factory: Callable[[int], World] | None = None,
    seed: int = 0,
    marker_tolerance_px: float = 3.0,
    pose_tolerance_m: float = 0.002,
    pose_tolerance_deg: float = 1.0,
    probe_offset_m: tuple[float, float, float] = (0.0, 0.0, -0.1),
) -> None:
    """Hold ``world`` to the World contract (see the module docs); returns when it meets it.

    Args:
        world: The world to check; a fresh one (camera at home). It is left at home.
        factory: Builds a world from a seed, for the seed-determinism check (skipped when None).
        seed: The seed given to ``factory``.
        marker_tolerance_px: Largest distance [px] between a marker corner projected from the
            layout and its detection.
        pose_tolerance_m, pose_tolerance_deg: How close [m], [deg] a motion must arrive.
        probe_offset_m: The reachable target of the motion checks: the home view moved by this
            offset [m, base frame] (default 0.1 m towards the table).

    Raises:
        WorldCheckError: The first check that fails, by name, and what was wrong.
    """
    _check_attributes(world)
    _check_home(world, tol_m=pose_tolerance_m, tol_deg=pose_tolerance_deg)
    _check_approach(world, tol_m=pose_tolerance_m)
    obs = _check_observation(world)
    _check_frames(world, obs, tolerance_px=marker_tolerance_px)
    T_probe = np.array(world.T_base_home, dtype=float)
    T_probe[:3, 3] += np.asarray(probe_offset_m, dtype=float)
    T_outside = _outside_target(world)
    reachable = _plan_check(world, T_probe, "a reachable target")
    if not reachable.ok:
        raise _fail(
            "check without moving",
            f"the home view moved by {list(probe_offset_m)} m is refused "
            f"({reachable.reason}); give a probe_offset_m the arm can reach",
        )
    if _plan_check(world, T_outside, "a target outside the bounds").ok:
        raise _fail("check without moving", "check_camera() accepts a target outside the world's bounds")
    _check_refusal(world, T_outside)
    _check_motion(world, T_probe, tol_m=pose_tolerance_m, tol_deg=pose_tolerance_deg)
    if factory is not None:
        _check_determinism(factory, seed, T_probe)
