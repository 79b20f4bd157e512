"""The twin camera renders the twin where its joints are, and follows them when they move."""

from __future__ import annotations

import numpy as np

from apvlm.core.geometry import make_transform
from apvlm.world.real.devices import Camera
from apvlm.world.real.twin_camera import TwinCamera


def test_renders_the_twin_at_its_configuration(sim_world, rendered):
    camera: Camera = TwinCamera(sim_world)
    assert camera.name == "twin"
    assert camera.intrinsics == sim_world.intrinsics
    frame = camera.capture(depth=True)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (480, 640, 3)
    assert frame.depth is not None and frame.depth.dtype == np.float32
    np.testing.assert_array_equal(frame.rgb, rendered.rgb)
    np.testing.assert_array_equal(frame.depth, rendered.depth)
    colour_only = camera.capture()
    assert colour_only.depth is None, "depth is rendered only when asked for"
    np.testing.assert_array_equal(colour_only.rgb, rendered.rgb)
    camera.close()


def test_moving_the_twin_changes_the_image(sim_world, rendered):
    camera = TwinCamera(sim_world)
    home = sim_world.T_base_cam
    T_moved = make_transform(home[:3, :3], home[:3, 3] + np.array([0.15, -0.1, 0.05]))
    sim_world.pose_arm_for_drawing(T_moved)
    try:
        np.testing.assert_allclose(sim_world.T_base_cam[:3, 3], T_moved[:3, 3], atol=1e-3)
        frame = camera.capture(depth=True)
        assert np.abs(frame.rgb.astype(int) - rendered.rgb).mean() > 5.0
        assert frame.depth is not None
        np.testing.assert_array_equal(frame.rgb, sim_world.observe().rgb)
        # 5 cm higher: the table is farther away
        assert np.nanmedian(frame.depth) > np.nanmedian(rendered.depth) + 0.03
    finally:
        sim_world.pose_arm_for_drawing(home)
