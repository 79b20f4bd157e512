"""The Enhanced Observation: pose sources (markers, fallback, kinematics, none) and grid accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from marker_views import SCENES, mask_markers

from apvlm.core.geometry import invert_transform, look_down_rotation, make_transform, rot_x
from apvlm.perception.camera import Intrinsics, project_points
from apvlm.perception.errors import OverlayError
from apvlm.perception.grid import grid_spec
from apvlm.perception.observer import EnhancedObserver
from apvlm.perception.projection import project_grid


def grid_error_px(eo, world_T_base_cam: np.ndarray, intrinsics: Intrinsics) -> float:
    """Largest pixel distance between the drawn grid and the true grid, over in-image vertices."""
    uv_true, _, in_image = project_points(eo.grid.positions_base, world_T_base_cam, intrinsics)
    assert in_image.sum() >= 8
    return float(np.linalg.norm(eo.projection.uv[in_image] - uv_true[in_image], axis=1).max())


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("kind", ["3D", "2D"])
def test_home_grid_reprojects_within_2px(worlds, scene: str, kind: str) -> None:
    world = worlds[scene]
    obs = world.observe(depth=False)
    eo = EnhancedObserver(world.markers, grid_spec(kind)).observe(obs.rgb, obs.intrinsics, obs.T_base_cam)
    assert eo.source == "markers" and "fused" in eo.note
    assert grid_error_px(eo, obs.T_base_cam, obs.intrinsics) <= 2.0
    assert eo.image.shape == obs.rgb.shape and not np.array_equal(eo.image, obs.rgb)


def test_one_marker_is_enough(world) -> None:
    obs = world.observe(depth=False)
    for keep in (0, 3, 4):
        rgb = mask_markers(obs.rgb, world, obs.T_base_cam, {keep})
        eo = EnhancedObserver(world.markers, grid_spec("3D")).observe(rgb, obs.intrinsics, obs.T_base_cam)
        assert eo.source == "markers" and eo.marker_estimate.inlier_ids == (keep,)
        assert grid_error_px(eo, obs.T_base_cam, obs.intrinsics) <= 5.0
    # Without kinematics (a photo) too: the consensus picks the right IPPE solution by itself;
    # the grid is then only as good as that one marker's tilt (the reference marker here).
    rgb = mask_markers(obs.rgb, world, obs.T_base_cam, {0})
    eo = EnhancedObserver(world.markers, grid_spec("3D")).observe(rgb, obs.intrinsics, None)
    assert eo.source == "markers" and grid_error_px(eo, obs.T_base_cam, obs.intrinsics) <= 5.0


def test_no_marker_falls_back_and_says_so(world) -> None:
    observer = EnhancedObserver(world.markers, grid_spec("3D"))
    home = world.observe(depth=False)
    blank = mask_markers(home.rgb, world, home.T_base_cam, set())

    # Fresh observer: kinematics only.
    eo = observer.observe(blank, home.intrinsics, home.T_base_cam)
    assert eo.source == "kinematics" and "no marker visible" in eo.note and eo.marker_estimate is None
    np.testing.assert_allclose(eo.T_cam_base, invert_transform(home.T_base_cam))

    # After a good marker estimate, a marker-less image from another pose gets that estimate
    # carried over by the kinematic motion. Simulate a hand-eye error: the kinematics reports
    # the camera 8 mm and 1 degree off, so carried-over must beat raw kinematics.
    error = make_transform(rot_x(np.deg2rad(1.0)), [0.008, 0.0, 0.0])
    eo = observer.observe(home.rgb, home.intrinsics, home.T_base_cam @ error)
    assert eo.source == "markers"
    T_new = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(20.0)), [0.0, 0.15, 0.7])
    new = world.render_view(T_new)
    blank = mask_markers(new.rgb, world, T_new, set())
    eo = observer.observe(blank, new.intrinsics, T_new @ error)
    assert eo.source == "fallback" and "no marker visible" in eo.note and "moved with the kinematics" in eo.note
    carried = grid_error_px(eo, T_new, new.intrinsics)
    assert carried <= 3.0
    raw = project_grid(eo.grid, invert_transform(T_new @ error), new.intrinsics)
    uv_true, _, in_image = project_points(eo.grid.positions_base, T_new, new.intrinsics)
    assert np.linalg.norm(raw.uv[in_image] - uv_true[in_image], axis=1).max() > 3 * carried

    # A photo without markers and no history: no grid, and the observation says so.
    eo = EnhancedObserver(world.markers, grid_spec("3D")).observe(blank, new.intrinsics, None)
    assert eo.source == "none" and eo.projection is None and np.array_equal(eo.image, blank)


def test_bad_image_is_refused(world) -> None:
    observer = EnhancedObserver(world.markers, grid_spec("2D"))
    with pytest.raises(OverlayError, match="640x480"):
        observer.observe(np.zeros((240, 320, 3), np.uint8), world.intrinsics)
