"""ArUco detection: each marker's own pose against the simulator, and what masking hides."""

from __future__ import annotations

import numpy as np
import pytest
from marker_views import SCENES, VIEWS, card_mask, mask_markers, pose_error

from apvlm.core.geometry import invert_transform
from apvlm.perception.detection import detect_markers


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("view", ["home", *VIEWS])
def test_each_marker_pose_matches_the_simulator(worlds, scene: str, view: str) -> None:
    world = worlds[scene]
    obs = world.observe(depth=False) if view == "home" else world.render_view(VIEWS[view])
    layout = world.markers
    detections = detect_markers(obs.rgb, layout, obs.intrinsics)
    assert len(detections) >= 3
    T_cam_base_true = invert_transform(obs.T_base_cam)
    # Each marker seen whole (no pixel of its card is the arm's), at least 30 px wide and not
    # grazing, alone: within 10 mm and 2.5 degrees. (Smaller, farther markers drift in depth: 23 mm
    # at 26 px, 1 m away; fusion fixes that. A 38 px marker's orientation from its four corners
    # moves by tenths of a degree with sub-pixel changes of the image: marker 3 at home reads 1.6
    # degrees off with the camera 0.04 mm and 0.004 degrees from home, 2.3 with it exactly there.)
    arm = np.isin(
        world.renderer.body_ids(world.data, None if view == "home" else VIEWS[view]), list(world.built.robot_bodies)
    )
    well_seen = [
        d
        for d in detections
        if d.view_angle < np.deg2rad(60.0)
        and d.side_px >= 30.0
        and not np.any(arm & card_mask(world, obs.T_base_cam, d.id))
    ]
    assert well_seen
    for d in well_seen:
        T_true = T_cam_base_true @ layout.by_id(d.id).T_base_marker
        dt, dr = pose_error(d.T_cam_marker, T_true)
        assert dt <= 0.010 and dr <= 2.5, (d.id, dt, dr)


@pytest.mark.slow
def test_masked_image_has_no_marker(world) -> None:
    obs = world.observe(depth=False)
    rgb = mask_markers(obs.rgb, world, obs.T_base_cam, keep=set())
    assert detect_markers(rgb, world.markers, obs.intrinsics) == []
