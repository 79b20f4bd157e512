"""Render options: shadows and supersampling are off by default, and change only what they say."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.scene import load_scene
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld


def test_supersampling_takes_small_factors_only():
    with pytest.raises(ConfigError, match="supersample 5 must be 1, 2, 3 or 4"):
        CameraConfig(supersample=5)


@pytest.mark.slow
def test_shadows_darken_the_table_beside_the_objects_and_are_off_by_default():
    plain = SimWorld(load_scene("golfball_mug"), "panda")
    shadowed = SimWorld(load_scene("golfball_mug"), "panda", camera=CameraConfig(shadows=True))
    try:
        assert not plain.model.light_castshadow.any() and plain.model.vis.quality.shadowsize == 0
        assert shadowed.model.light_castshadow.all() and shadowed.model.vis.quality.shadowsize > 0
        a, b = plain.observe(depth=False).rgb.astype(float), shadowed.observe(depth=False).rgb.astype(float)
        darker = (a - b).mean(axis=2) > 20.0  # the shadows fall on the table, the markers stay
        assert 0.02 < darker.mean() < 0.5
        brighter = (b > a + 2.0).any(axis=2).mean()
        assert brighter < 0.01, brighter  # a shadow takes light away (0.4 % of pixels, at edges, brighten)
    finally:
        plain.close()
        shadowed.close()


@pytest.mark.slow
def test_a_supersampled_image_is_the_plain_one_smoothed_and_depth_and_segmentation_stay():
    plain = SimWorld(load_scene("golfball_mug"), "panda")
    smooth = SimWorld(load_scene("golfball_mug"), "panda", camera=CameraConfig(supersample=2))
    try:
        a, b = plain.observe(depth=True), smooth.observe(depth=True)
        assert b.rgb.shape == a.rgb.shape
        diff = np.abs(a.rgb.astype(float) - b.rgb.astype(float))
        assert diff.mean() < 2.0 and diff.max() > 20.0  # the same picture, but for its edges
        assert np.array_equal(a.depth, b.depth)
        goal = plain.placement.T_base_goal
        assert np.array_equal(plain.renderer.body_ids(plain.data, goal), smooth.renderer.body_ids(smooth.data, goal))
    finally:
        plain.close()
        smooth.close()
