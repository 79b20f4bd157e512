"""Grid projection: vertices behind and off the image reported, not clamped; lens distortion."""

from __future__ import annotations

import cv2
import numpy as np

from apvlm.core.geometry import invert_transform, look_at_rotation, look_down_rotation, make_transform
from apvlm.perception.camera import Intrinsics
from apvlm.perception.drawing import OverlayStyle, draw_grid
from apvlm.perception.grid import Grid, grid_spec
from apvlm.perception.marker_layout import default_layout
from apvlm.perception.projection import project_grid

ANCHOR = default_layout().reference.T_base_marker
INTR = Intrinsics(width=400, height=300, fx=300.0, fy=300.0, cx=199.5, cy=149.5)


def test_vertices_behind_and_off_image_are_reported_not_clamped() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    # Camera inside the cube, at vertex column (1; 1), 0.15 m high, looking along base +y.
    eye = np.array([-0.1, 0.3, 0.15])
    T_base_cam = make_transform(look_at_rotation(eye, eye + [0.0, 1.0, 0.0]), eye)
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    behind = set(proj.behind_ids)
    assert behind == {v.id for v in grid.vertices if v.index[1] <= 1}
    assert np.isnan(proj.uv[list(behind)]).all()
    off = set(proj.off_image_ids)
    assert off and not (off & behind)
    for i in off:  # really outside, not pulled to the border
        u, v = proj.uv[i]
        assert u < -0.5 or u > INTR.width - 0.5 or v < -0.5 or v > INTR.height - 0.5
    image, boxes, _ = draw_grid(
        np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, style=OverlayStyle(legend=False)
    )
    assert set(boxes) == set(proj.visible_ids)
    # Lines reach the border (clipped there) but nothing piles up on the border rows.
    assert image[0].any() or image[-1].any() or image[:, 0].any() or image[:, -1].any()
    border = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]])
    assert (border.sum(axis=1) > 0).mean() < 0.2


def test_distorted_lens_projects_like_opencv() -> None:
    intrinsics = Intrinsics(400, 300, 300.0, 300.0, 199.5, 149.5, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    grid = Grid(grid_spec("2D"), ANCHOR)
    T_cam_base = invert_transform(make_transform(look_down_rotation(), [0.0, 0.4, 0.9]))
    proj = project_grid(grid, T_cam_base, intrinsics)
    rvec, _ = cv2.Rodrigues(T_cam_base[:3, :3])
    expected, _ = cv2.projectPoints(grid.positions_base, rvec, T_cam_base[:3, 3], intrinsics.K, intrinsics.distortion)
    ok = proj.in_image
    assert ok.sum() >= 12
    np.testing.assert_allclose(proj.uv[ok], expected.reshape(-1, 2)[ok], atol=1e-6)
