"""The markers on a wood-grain or cloth table (and under soft shadows) are found as on the plain one.

From home, the fused camera pose must lie within 5 mm and 1 degree of the simulator's, from the
same markers as on the plain table. Measured when this was written, on a catalogue scene (a
golf ball in a coffee mug, a cereal bowl): 1.6 mm and 0.11 degrees on every table, 1.5 mm and
0.11 degrees with shadows, 0.6 mm and 0.05 degrees with 2x supersampling.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from marker_views import pose_error

from apvlm.core.scene import scene_from_dict
from apvlm.perception.detection import detect_markers
from apvlm.perception.marker_pose import estimate_camera_pose
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld


def _scene(table: str):
    return scene_from_dict(
        {
            "name": f"mug_on_{table}",
            "query": "What is inside the mug?",
            "table": table,
            "objects": [
                {"name": "mug", "kind": "coffee_mug", "pos": [0.12, 0.48, 0.0]},
                {"name": "ball", "kind": "golf_ball", "inside": "mug", "target": True},
                {"name": "bowl", "kind": "cereal_bowl", "pos": [-0.2, 0.52, 0.0]},
            ],
        }
    )


def _home_estimate(table: str, camera: CameraConfig):
    world = SimWorld(_scene(table), "panda", camera=camera)
    try:
        obs = world.observe(depth=False)
        detections = detect_markers(obs.rgb, world.markers, obs.intrinsics)
        return obs, detections, estimate_camera_pose(detections, world.markers, obs.intrinsics)
    finally:
        world.close()


@pytest.mark.slow
@pytest.mark.parametrize(("table", "shadows"), [("wood", False), ("cloth", False), ("wood", True)])
def test_the_home_pose_from_markers_on_a_textured_table_is_within_5_mm_and_1_degree(table, shadows):
    _, plain, _ = _home_estimate("plain", CameraConfig())
    obs, detections, estimate = _home_estimate(table, CameraConfig(shadows=shadows))
    assert sorted(d.id for d in detections) == sorted(d.id for d in plain)
    assert estimate is not None and estimate.rms_px < 1.0
    dt, dr = pose_error(estimate.T_base_cam, obs.T_base_cam)
    assert dt <= 0.005 and dr <= 1.0, (dt, dr)


@pytest.mark.slow
def test_a_textured_table_is_drawn_with_its_texture():
    plain, _, _ = _home_estimate("plain", CameraConfig())
    wood, _, _ = _home_estimate("wood", CameraConfig())
    # the table's pixels (the image's middle band, between the markers) vary on wood, not on the plain top
    band = (slice(200, 300), slice(0, 640))
    grey = [cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2GRAY)[band].astype(float) for obs in (plain, wood)]
    assert np.std(grey[1]) > 3.0 * np.std(grey[0]) + 2.0, [np.std(g) for g in grey]
