"""Drawing: clipped lines, labels beside their vertices, level colours, camera and visited marks."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.core.geometry import invert_transform, look_down_rotation, make_transform
from apvlm.perception.camera import Intrinsics, project_points
from apvlm.perception.drawing import draw_grid
from apvlm.perception.grid import Grid, grid_spec
from apvlm.perception.marker_layout import default_layout
from apvlm.perception.projection import project_grid

ANCHOR = default_layout().reference.T_base_marker
INTR = Intrinsics(width=400, height=300, fx=300.0, fy=300.0, cx=199.5, cy=149.5)


def test_draw_grid_has_keyword_style():
    import inspect

    params = inspect.signature(draw_grid).parameters
    assert params["labels"].kind is inspect.Parameter.KEYWORD_ONLY


def test_lines_are_clipped_where_they_cross_the_image_edge() -> None:
    grid = Grid(grid_spec("2D"), ANCHOR)
    T_base_cam = make_transform(look_down_rotation(), [0.0, 0.4, 0.45])  # close: the grid overflows
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    assert proj.off_image_ids and proj.visible_ids
    image, _, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    # The line y = 0.5 (row j=2) runs off both sides: it is drawn up to the left and right edges.
    v = int(round(project_points(np.array([[0.0, 0.5, 0.1]]), T_base_cam, INTR)[0][0, 1]))
    assert image[v - 1 : v + 2, 0].any() and image[v - 1 : v + 2, -1].any()


@pytest.mark.slow
def test_labels_sit_next_to_their_vertices_and_can_be_switched_off() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    T_base_cam = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(30.0)), [0.0, -0.1, 0.9])
    T_cam_base = invert_transform(T_base_cam)
    for intrinsics, size in ((INTR, (300, 400)), (Intrinsics(1600, 1200, 1200.0, 1200.0, 799.5, 599.5), (1200, 1600))):
        proj = project_grid(grid, T_cam_base, intrinsics)
        blank = np.full((*size, 3), 128, np.uint8)
        image, boxes, _ = draw_grid(blank, grid, proj, T_cam_base, intrinsics)
        assert set(boxes) == set(proj.visible_ids) and len(boxes) >= 20
        scale = size[0] / 480
        heights = []
        for i, (x0, y0, x1, y1) in boxes.items():
            u, v = proj.uv[i]
            # Nearest box point within a few label heights of the vertex.
            du = max(x0 - u, 0, u - x1)
            dv = max(y0 - v, 0, v - y1)
            assert np.hypot(du, dv) <= 3 * (y1 - y0) + 6 * scale, (grid.vertices[i].label, (u, v), (x0, y0, x1, y1))
            heights.append(y1 - y0)
            # The box really holds drawn text: its pixels differ from the blank image.
            assert (image[y0:y1, x0:x1] != 128).any()
        # Font scales with the image: labels on the 1200 px image are ~4x taller.
        if size[0] == 300:
            small = np.median(heights)
        else:
            assert np.median(heights) > 3.0 * small
        # Labels hardly overlap each other (at most a sliver of a box).
        b = list(boxes.values())
        for k in range(len(b)):
            for m in range(k + 1, len(b)):
                w = min(b[k][2], b[m][2]) - max(b[k][0], b[m][0])
                h = min(b[k][3], b[m][3]) - max(b[k][1], b[m][1])
                area = min((bb[2] - bb[0]) * (bb[3] - bb[1]) for bb in (b[k], b[m]))
                assert max(w, 0) * max(h, 0) <= 0.1 * area
    proj = project_grid(grid, T_cam_base, INTR)
    plain, boxes, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    labelled, _, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR)
    assert boxes == {} and plain.any() and (labelled != plain).any()


def test_levels_are_coloured_apart() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    T_base_cam = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(30.0)), [0.0, -0.1, 0.9])
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    image, _, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    colours = set()
    for i in proj.visible_ids:
        u, v = np.round(proj.uv[i]).astype(int)
        colours.add((grid.vertices[i].index[2], tuple(image[v, u])))
    by_level = {}
    for level, colour in colours:
        by_level.setdefault(level, set()).add(colour)
    assert len(by_level) == 4
    firsts = [sorted(c)[0] for c in by_level.values()]
    assert len(set(firsts)) == 4


def test_camera_and_visited_vertices_are_marked() -> None:
    grid = Grid(grid_spec("3D"), ANCHOR)
    T_base_cam = make_transform(look_down_rotation(), [-0.1, 0.3, 0.8])
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    base, _, cam_none = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    visited = grid.vertex_id(0, 1, 0)
    marked, _, cam_uv = draw_grid(
        np.zeros((300, 400, 3), np.uint8),
        grid,
        proj,
        T_cam_base,
        INTR,
        labels=False,
        camera_position_base=np.array([-0.1, 0.3, 0.8]),
        visited_vertex_ids=[visited],
    )
    assert cam_none is None
    np.testing.assert_allclose(cam_uv, [INTR.cx, INTR.cy], atol=1e-6)  # straight below the camera
    diff = np.argwhere((marked != base).any(axis=2))
    u, v = proj.uv[visited]
    near_visited = np.hypot(diff[:, 1] - u, diff[:, 0] - v) < 12
    near_camera = np.hypot(diff[:, 1] - cam_uv[0], diff[:, 0] - cam_uv[1]) < 20
    assert near_visited.any() and near_camera.any() and (near_visited | near_camera).all()


def test_the_papers_xy_labels_drop_the_level_from_the_labels_and_the_colours() -> None:
    from apvlm.perception.drawing import OverlayStyle

    grid = Grid(grid_spec("3D"), ANCHOR)
    T_cam_base = invert_transform(make_transform(look_down_rotation(rot_x_rad=np.deg2rad(30.0)), [0.0, -0.1, 0.9]))
    proj = project_grid(grid, T_cam_base, INTR)
    blank = np.full((300, 400, 3), 128, np.uint8)
    ours, ours_boxes, _ = draw_grid(blank, grid, proj, T_cam_base, INTR)
    papers, papers_boxes, _ = draw_grid(blank, grid, proj, T_cam_base, INTR, levels=False)
    style = OverlayStyle()
    # level 1's colour is the plane colour, the one colour of the paper's drawing
    others = [c for c in style.level_colors[:4] if c != style.plane_color]
    for color in others:
        assert np.all(ours == color, axis=-1).sum() > 10
        assert np.all(papers == color, axis=-1).sum() == 0
    assert np.all(papers == style.plane_color, axis=-1).sum() > 10
    # every visible vertex is labelled in both, and "(x; y)" is narrower than "(x; y; z)"
    assert set(ours_boxes) == set(papers_boxes) == set(proj.visible_ids)
    for i in ours_boxes:
        assert papers_boxes[i][2] - papers_boxes[i][0] < ours_boxes[i][2] - ours_boxes[i][0]
    # no legend of level colours in the paper's drawing: its top-left corner is left as it was
    assert np.array_equal(papers[:12, :12], blank[:12, :12]) and not np.array_equal(ours[:12, :12], blank[:12, :12])


def _place_by_the_rule(uv, size, gap, taken, image_wh):
    """The label placement rule, written out one candidate and one obstacle at a time."""
    w, h = size
    u, v = int(round(uv[0])), int(round(uv[1]))
    candidates = []
    for far in (0, h + gap // 2, 2 * h + gap):
        candidates += [
            (u + gap, v - gap - h - far),
            (u + gap, v + gap + far),
            (u - gap - w, v - gap - h - far),
            (u - gap - w, v + gap + far),
            (u + gap + far // 2, v - h // 2),
            (u - gap - w - far // 2, v - h // 2),
        ]
    best = None
    for k, (x0, y0) in enumerate(candidates):
        box = (x0, y0, x0 + w, y0 + h)
        covered = 0
        for t in taken:
            ow = min(box[2], t[2]) - max(box[0], t[0])
            oh = min(box[3], t[3]) - max(box[1], t[1])
            covered += max(ow, 0) * max(oh, 0)
        outside = (max(0, -x0) + max(0, box[2] - image_wh[0])) * h + (max(0, -y0) + max(0, box[3] - image_wh[1])) * w
        if best is None or (covered + 2 * outside, k) < best[0]:
            best = ((covered + 2 * outside, k), box)
    return best[1]


def test_a_label_goes_to_the_first_free_side_else_the_least_covered_one() -> None:
    from apvlm.perception.drawing import _place_label

    size, gap, wh = (40, 12), 4, (400, 300)
    free = _place_label(np.array([200.0, 150.0]), size, gap, np.empty((0, 4)), wh)
    assert free == (204, 134, 244, 146)  # above right, the first candidate
    # above right taken: below right, the next one
    assert _place_label(np.array([200.0, 150.0]), size, gap, np.array([free]), wh) == (204, 154, 244, 166)
    # at the top-right corner: the boxes that stay inside the image win over the nearer ones
    corner = _place_label(np.array([395.0, 3.0]), size, gap, np.empty((0, 4)), wh)
    assert corner == (351, 7, 391, 19)  # below left
    # the two inner rings covered: pushed out to the outer one
    rings = np.array([[150, 120, 250, 180]])
    assert _place_label(np.array([200.0, 150.0]), size, gap, rings, wh) == (204, 106, 244, 118)


def test_label_placement_is_the_rule_on_random_crowds() -> None:
    from apvlm.perception.drawing import _place_label

    rng = np.random.default_rng(3)
    for _ in range(300):
        wh = (int(rng.integers(100, 700)), int(rng.integers(100, 500)))
        uv = rng.uniform(-20, max(wh) + 20, size=2)
        size = (int(rng.integers(10, 80)), int(rng.integers(6, 20)))
        gap = int(rng.integers(2, 8))
        corners = rng.integers(-30, max(wh) + 30, size=(int(rng.integers(0, 40)), 2))
        taken = np.column_stack([corners, corners + rng.integers(1, 60, size=corners.shape)])
        expected = _place_by_the_rule(uv, size, gap, [tuple(t) for t in taken.tolist()], wh)
        assert _place_label(uv, size, gap, taken, wh) == expected
