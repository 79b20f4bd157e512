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


def test_line_segments_are_clipped_to_the_near_plane_and_the_image_and_keep_their_lines_order() -> None:
    from apvlm.perception.projection import NEAR_M, line_segments_px

    a = np.array(
        [
            [0.0, 0.0, 1.0],  # 0: wholly inside the image
            [0.0, 0.0, -1.0],  # 1: from behind the camera to in front of it: cut at the near plane
            [0.0, 0.0, -1.0],  # 2: wholly behind: no segment
            [-10.0, 0.0, 1.0],  # 3: across the image from far left to far right: cut at both edges
            [5.0, 5.0, 1.0],  # 4: wholly outside the image: no segment
        ]
    )
    b = np.array([[0.1, 0.1, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -0.5], [10.0, 0.0, 1.0], [6.0, 5.0, 1.0]])
    line, p, q = line_segments_px(a, b, INTR, pieces=1)
    assert line.tolist() == [0, 1, 3]
    np.testing.assert_allclose(p[0], [INTR.cx, INTR.cy])
    np.testing.assert_allclose(q[0], [INTR.cx + 30.0, INTR.cy + 30.0])
    # the near plane cut: (0, 0, NEAR_M) projects onto the principal point, like (0, 0, 1)
    np.testing.assert_allclose(p[1], [INTR.cx, INTR.cy])
    assert NEAR_M > 0
    np.testing.assert_allclose([p[2], q[2]], [[-0.5, INTR.cy], [INTR.width - 0.5, INTR.cy]])
    # pieces: each line in as many segments, in order from a to b, end to end
    line, p, q = line_segments_px(a[:1], b[:1], INTR, pieces=4)
    assert line.tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(p[1:], q[:-1])
    np.testing.assert_allclose([p[0], q[-1]], [[INTR.cx, INTR.cy], [INTR.cx + 30.0, INTR.cy + 30.0]])
