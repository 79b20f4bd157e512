"""Pose fusion: the consensus over markers, outliers, grazing views, and the kinematic prior."""

from __future__ import annotations

import numpy as np
import pytest
from marker_views import SCENES, SIDE, VIEWS, mask_markers, pose_error

from apvlm.core.geometry import invert_transform, look_down_rotation, make_transform
from apvlm.perception.detection import MarkerDetection, detect_markers
from apvlm.perception.marker_pose import estimate_camera_pose


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("view", ["home", *VIEWS])
def test_fused_pose_matches_the_simulator(worlds, scene: str, view: str) -> None:
    world = worlds[scene]
    obs = world.observe(depth=False) if view == "home" else world.render_view(VIEWS[view])
    layout = world.markers
    detections = detect_markers(obs.rgb, layout, obs.intrinsics)
    T_cam_base_true = invert_transform(obs.T_base_cam)
    # The fused estimate: the reference marker's pose in the camera, and the camera pose.
    estimate = estimate_camera_pose(detections, layout, obs.intrinsics)
    assert estimate is not None and len(estimate.inlier_ids) >= 3
    T_ref_est = estimate.T_cam_base @ layout.reference.T_base_marker
    dt, dr = pose_error(T_ref_est, T_cam_base_true @ layout.reference.T_base_marker)
    assert dt <= 0.010 and dr <= 2.0
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.005 and dr <= 0.5, (dt, dr)
    assert estimate.rms_px < 1.0


@pytest.mark.slow
def test_grazing_marker_does_not_drag_the_fused_pose(world) -> None:
    obs = world.render_view(SIDE)
    detections = detect_markers(obs.rgb, world.markers, obs.intrinsics)
    grazing = [d for d in detections if d.view_angle > np.deg2rad(60.0)]
    assert grazing, "the side view should see a marker at a grazing angle"
    estimate = estimate_camera_pose(detections, world.markers, obs.intrinsics)
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.005 and dr <= 0.5
    # And the grazing marker alone would put the camera far off (why it must not be averaged in).
    worst = max(grazing, key=lambda d: d.view_angle)
    T_alone = invert_transform(worst.T_cam_marker @ invert_transform(world.markers.by_id(worst.id).T_base_marker))
    assert pose_error(T_alone, obs.T_base_cam)[1] > 2.0 * dr


def test_inconsistent_marker_is_rejected_as_outlier(world) -> None:
    obs = world.render_view(VIEWS["front"])
    detections = detect_markers(obs.rgb, world.markers, obs.intrinsics)
    clean = estimate_camera_pose(detections, world.markers, obs.intrinsics)
    # A marker moved on the table / misdetected: its corners 15 px off and its pose tilted 30 deg.
    bad = detections[0]
    tilt = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(30.0)) @ look_down_rotation().T, [0, 0, 0])
    moved = MarkerDetection(
        id=bad.id,
        corners_px=bad.corners_px + np.array([15.0, -10.0]),
        T_cam_marker=bad.T_cam_marker @ tilt,
        T_cam_marker_alt=bad.T_cam_marker_alt @ tilt,
        reprojection_px=bad.reprojection_px,
        ambiguity=bad.ambiguity,
        side_px=bad.side_px,
        view_angle=bad.view_angle,
    )
    estimate = estimate_camera_pose([moved, *detections[1:]], world.markers, obs.intrinsics)
    assert bad.id in estimate.outlier_ids and bad.id not in estimate.inlier_ids
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.005 and dr <= 0.5
    assert pose_error(estimate.T_base_cam, clean.T_base_cam)[0] < 0.005


def test_single_marker_pose_and_prior(world) -> None:
    obs = world.observe(depth=False)
    rgb = mask_markers(obs.rgb, world, obs.T_base_cam, keep={0})
    detections = detect_markers(rgb, world.markers, obs.intrinsics)
    assert [d.id for d in detections] == [0]
    estimate = estimate_camera_pose(
        detections, world.markers, obs.intrinsics, prior_T_cam_base=invert_transform(obs.T_base_cam)
    )
    assert estimate.inlier_ids == (0,)
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.010 and dr <= 2.0
    # A prior far from every hypothesis rejects the markers instead of trusting them blindly.
    far = invert_transform(make_transform(look_down_rotation(), [0.5, 0.5, 0.5]))
    assert estimate_camera_pose(detections, world.markers, obs.intrinsics, prior_T_cam_base=far) is None


def test_no_marker_gives_no_estimate(world) -> None:
    assert estimate_camera_pose([], world.markers, world.intrinsics) is None
