"""Marker detection, per-marker pose, fusion into T_cam_base, and layout files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apvlm.core.geometry import invert_transform, look_at_rotation, look_down_rotation, make_transform, rotation_angle
from apvlm.perception.markers import (
    MarkerDetection,
    MarkerLayoutError,
    card_size,
    default_layout,
    detect_markers,
    estimate_camera_pose,
    load_layout,
)
from apvlm.core.scene import load_scene, packaged_scenes
from apvlm.world.sim.world import SimWorld

SCENES = sorted(packaged_scenes())


def look_at(eye, target) -> np.ndarray:
    return make_transform(look_at_rotation(np.asarray(eye), np.asarray(target)), eye)


# Three views besides home that each see four or more markers, from different sides and tilts.
VIEWS = {
    "tilt_x": make_transform(look_down_rotation(rot_x_rad=np.deg2rad(35.0)), [-0.1, 0.1, 0.6]),
    "front": look_at([0.0, -0.05, 0.6], [0.0, 0.45, 0.0]),
    "right": look_at([0.35, 0.25, 0.6], [0.0, 0.4, 0.0]),
}
# Oblique view that sees marker 8 at a grazing angle, far away, beside good markers.
SIDE = look_at([-0.45, 0.0, 0.55], [-0.05, 0.4, 0.0])


@pytest.fixture(scope="module")
def worlds():
    built = {name: SimWorld(load_scene(name), "panda", seed=None) for name in SCENES}
    yield built
    for world in built.values():
        world.close()


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation [m], rotation [deg]) between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(np.rad2deg(rotation_angle(T_a[:3, :3], T_b[:3, :3])))


def mask_markers(rgb: np.ndarray, world: SimWorld, T_base_cam: np.ndarray, keep: set[int]) -> np.ndarray:
    """Paint every marker card except ``keep`` in the table colour (projected with the true pose)."""
    import cv2

    from apvlm.perception.camera import project_points

    out = rgb.copy()
    colour = tuple(int(c) for c in np.median(rgb.reshape(-1, 3), axis=0))
    h = 0.5 * card_size(world.markers) * 1.15
    square = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    for marker in world.markers.markers:
        if marker.id in keep:
            continue
        corners = square @ marker.T_base_marker[:3, :3].T + marker.T_base_marker[:3, 3]
        uv, in_front, _ = project_points(corners, T_base_cam, world.intrinsics)
        if in_front.all():
            cv2.fillConvexPoly(out, np.round(uv).astype(np.int32), colour)
    return out


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("view", ["home", *VIEWS])
def test_marker_poses_match_the_simulator(worlds, scene: str, view: str) -> None:
    world = worlds[scene]
    obs = world.observe(depth=False) if view == "home" else world.render_view(VIEWS[view])
    layout = world.markers
    detections = detect_markers(obs.rgb, layout, obs.intrinsics)
    assert len(detections) >= 3
    T_cam_base_true = invert_transform(obs.T_base_cam)
    # Each marker seen at least 30 px wide and not grazing, alone: within 10 mm and 2 degrees.
    # (Smaller, farther markers drift in depth: 23 mm at 26 px, 1 m away; fusion fixes that.)
    well_seen = [d for d in detections if d.view_angle < np.deg2rad(60.0) and d.side_px >= 30.0]
    assert well_seen
    for d in well_seen:
        T_true = T_cam_base_true @ layout.by_id(d.id).T_base_marker
        dt, dr = pose_error(d.T_cam_marker, T_true)
        assert dt <= 0.010 and dr <= 2.0, (d.id, dt, dr)
    # The fused estimate: the reference marker's pose in the camera, and the camera pose.
    estimate = estimate_camera_pose(detections, layout, obs.intrinsics)
    assert estimate is not None and len(estimate.inlier_ids) >= 3
    T_ref_est = estimate.T_cam_base @ layout.reference.T_base_marker
    dt, dr = pose_error(T_ref_est, T_cam_base_true @ layout.reference.T_base_marker)
    assert dt <= 0.010 and dr <= 2.0
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.005 and dr <= 0.5, (dt, dr)
    assert estimate.rms_px < 1.0


def test_grazing_marker_does_not_drag_the_fused_pose(worlds) -> None:
    world = worlds[SCENES[0]]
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


def test_inconsistent_marker_is_rejected_as_outlier(worlds) -> None:
    world = worlds[SCENES[0]]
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


def test_single_marker_pose_and_prior(worlds) -> None:
    world = worlds[SCENES[0]]
    obs = world.observe(depth=False)
    rgb = mask_markers(obs.rgb, world, obs.T_base_cam, keep={0})
    detections = detect_markers(rgb, world.markers, obs.intrinsics)
    assert [d.id for d in detections] == [0]
    estimate = estimate_camera_pose(detections, world.markers, obs.intrinsics, prior_T_cam_base=invert_transform(obs.T_base_cam))
    assert estimate.inlier_ids == (0,)
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.010 and dr <= 2.0
    # A prior far from every hypothesis rejects the markers instead of trusting them blindly.
    far = invert_transform(make_transform(look_down_rotation(), [0.5, 0.5, 0.5]))
    assert estimate_camera_pose(detections, world.markers, obs.intrinsics, prior_T_cam_base=far) is None


def test_no_marker_gives_no_estimate(worlds) -> None:
    world = worlds[SCENES[0]]
    obs = world.observe(depth=False)
    rgb = mask_markers(obs.rgb, world, obs.T_base_cam, keep=set())
    assert detect_markers(rgb, world.markers, obs.intrinsics) == []
    assert estimate_camera_pose([], world.markers, obs.intrinsics) is None


def _layout_doc() -> dict:
    return {
        "dictionary": "DICT_4X4_50",
        "size": 0.05,
        "reference_id": 4,
        "markers": [
            {"id": 4, "pos": [0.0, 0.4, 0.0]},
            {"id": 1, "position": [0.0, 0.1, 0.0], "euler_deg": [0.0, 0.0, 90.0]},
        ],
    }


def test_load_layout_toml_and_json(tmp_path) -> None:
    toml = tmp_path / "table.toml"
    toml.write_text(
        'dictionary = "DICT_4X4_50"\nsize = 0.05\nreference_id = 4\n'
        "[[markers]]\nid = 4\npos = [0.0, 0.4, 0.0]\n"
        "[[markers]]\nid = 1\nposition = [0.0, 0.1, 0.0]\neuler_deg = [0.0, 0.0, 90.0]\n"
    )
    js = tmp_path / "table.json"
    js.write_text(json.dumps(_layout_doc()))
    for path in (toml, js):
        layout = load_layout(path)
        assert [m.id for m in layout.markers] == [1, 4]
        assert layout.reference.id == 4
        np.testing.assert_allclose(layout.reference.position, [0.0, 0.4, 0.0])
        # Yaw 90 deg: the marker's x axis lies along base y.
        np.testing.assert_allclose(layout.by_id(1).T_base_marker[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"dictionary": "DICT_FOO"}, "dictionary"),
        ({"size": -1}, "size"),
        ({"reference_id": 7}, "reference_id"),
        ({"markers": []}, "markers"),
        ({"markers": [{"id": 60, "pos": [0, 0, 0]}]}, "markers[0].id"),
        ({"markers": [{"id": 1, "pos": [0, 0]}]}, "markers[0].pos"),
        ({"markers": [{"id": 1, "pos": [0, 0, 0]}, {"id": 1, "pos": [1, 0, 0]}]}, "markers[1].id"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_layout_names_file_and_field(tmp_path, change: dict, field: str) -> None:
    doc = {**_layout_doc(), **change}
    if "markers" in change and "reference_id" not in change:
        doc["reference_id"] = change["markers"][0]["id"] if change["markers"] else 0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(MarkerLayoutError) as info:
        load_layout(path)
    message = str(info.value)
    assert str(path) in message and f"'{field}'" in message and "\n" not in message


def test_layout_file_errors(tmp_path) -> None:
    with pytest.raises(MarkerLayoutError, match="cannot read"):
        load_layout(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("size = [")
    with pytest.raises(MarkerLayoutError, match="not valid TOML"):
        load_layout(broken)


def test_default_layout_round_trips_through_a_file(tmp_path) -> None:
    layout = default_layout()
    doc = {
        "reference_id": layout.reference_id,
        "markers": [{"id": m.id, "pos": m.position.tolist()} for m in layout.markers],
    }
    path = tmp_path / "default.json"
    path.write_text(json.dumps(doc))
    loaded = load_layout(path)
    for a, b in zip(layout.markers, loaded.markers):
        np.testing.assert_allclose(a.T_base_marker, b.T_base_marker)
