"""Enhanced Observation: pose sources, grid reprojection, clipping, labels, and `apvlm overlay`."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from apvlm.perception.camera import Intrinsics, project_points
from apvlm.core.geometry import invert_transform, look_at_rotation, look_down_rotation, make_transform, rot_x
from apvlm.perception.grid import Grid, grid_spec
from apvlm.perception.markers import card_size
from apvlm.perception.overlay import EnhancedObserver, OverlayError, draw_grid, project_grid
from apvlm.cli.overlay import IntrinsicsError, NoMarkerError, add_overlay_parser, load_intrinsics, overlay_command
from apvlm.core.scene import load_scene, packaged_scenes
from apvlm.world.sim.world import SimWorld

SCENES = sorted(packaged_scenes())


@pytest.fixture(scope="module")
def worlds():
    built = {name: SimWorld(load_scene(name), "panda", seed=None) for name in SCENES}
    yield built
    for world in built.values():
        world.close()


@pytest.fixture(scope="module")
def world(worlds):
    return worlds[SCENES[0]]


def mask_markers(rgb: np.ndarray, world: SimWorld, T_base_cam: np.ndarray, keep: set[int]) -> np.ndarray:
    """Paint every marker card except ``keep`` in the table colour."""
    out = rgb.copy()
    colour = tuple(int(c) for c in np.median(rgb.reshape(-1, 3), axis=0))
    h = 0.5 * card_size(world.markers) * 1.15
    square = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    for marker in world.markers.markers:
        if marker.id not in keep:
            corners = square @ marker.T_base_marker[:3, :3].T + marker.T_base_marker[:3, 3]
            uv, in_front, _ = project_points(corners, T_base_cam, world.intrinsics)
            if in_front.all():
                cv2.fillConvexPoly(out, np.round(uv).astype(np.int32), colour)
    return out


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


# -- projection and drawing on synthetic images --------------------------------------------------

INTR = Intrinsics(width=400, height=300, fx=300.0, fy=300.0, cx=199.5, cy=149.5)


def test_vertices_behind_and_off_image_are_reported_not_clamped() -> None:
    grid = Grid(grid_spec("3D"))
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
    image, boxes, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, style=style_legend_off())
    assert set(boxes) == set(proj.visible_ids)
    # Lines reach the border (clipped there) but nothing piles up on the border rows.
    assert image[0].any() or image[-1].any() or image[:, 0].any() or image[:, -1].any()
    border = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]])
    assert (border.sum(axis=1) > 0).mean() < 0.2


def style_legend_off():
    from apvlm.perception.overlay import OverlayStyle

    return OverlayStyle(legend=False)


def test_draw_grid_has_keyword_style():
    import inspect

    params = inspect.signature(draw_grid).parameters
    assert params["labels"].kind is inspect.Parameter.KEYWORD_ONLY


def test_lines_are_clipped_where_they_cross_the_image_edge() -> None:
    grid = Grid(grid_spec("2D"))
    T_base_cam = make_transform(look_down_rotation(), [0.0, 0.4, 0.45])  # close: the grid overflows
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    assert proj.off_image_ids and proj.visible_ids
    image, _, _ = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    # The line y = 0.5 (row j=2) runs off both sides: it is drawn up to the left and right edges.
    v = int(round(project_points(np.array([[0.0, 0.5, 0.1]]), T_base_cam, INTR)[0][0, 1]))
    assert image[v - 1 : v + 2, 0].any() and image[v - 1 : v + 2, -1].any()


def test_labels_sit_next_to_their_vertices_and_can_be_switched_off() -> None:
    grid = Grid(grid_spec("3D"))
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
    grid = Grid(grid_spec("3D"))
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
    grid = Grid(grid_spec("3D"))
    T_base_cam = make_transform(look_down_rotation(), [-0.1, 0.3, 0.8])
    T_cam_base = invert_transform(T_base_cam)
    proj = project_grid(grid, T_cam_base, INTR)
    base, _, cam_none = draw_grid(np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False)
    visited = grid.vertex_id(0, 1, 0)
    marked, _, cam_uv = draw_grid(
        np.zeros((300, 400, 3), np.uint8), grid, proj, T_cam_base, INTR, labels=False,
        camera_position_base=np.array([-0.1, 0.3, 0.8]), visited_vertex_ids=[visited],
    )
    assert cam_none is None
    np.testing.assert_allclose(cam_uv, [INTR.cx, INTR.cy], atol=1e-6)  # straight below the camera
    diff = np.argwhere((marked != base).any(axis=2))
    u, v = proj.uv[visited]
    near_visited = np.hypot(diff[:, 1] - u, diff[:, 0] - v) < 12
    near_camera = np.hypot(diff[:, 1] - cam_uv[0], diff[:, 0] - cam_uv[1]) < 20
    assert near_visited.any() and near_camera.any() and (near_visited | near_camera).all()


def test_distorted_lens_projects_like_opencv() -> None:
    intrinsics = Intrinsics(400, 300, 300.0, 300.0, 199.5, 149.5, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    grid = Grid(grid_spec("2D"))
    T_cam_base = invert_transform(make_transform(look_down_rotation(), [0.0, 0.4, 0.9]))
    proj = project_grid(grid, T_cam_base, intrinsics)
    rvec, _ = cv2.Rodrigues(T_cam_base[:3, :3])
    expected, _ = cv2.projectPoints(grid.positions_base, rvec, T_cam_base[:3, 3], intrinsics.K, intrinsics.distortion)
    ok = proj.in_image
    assert ok.sum() >= 12
    np.testing.assert_allclose(proj.uv[ok], expected.reshape(-1, 2)[ok], atol=1e-6)


# -- the command ---------------------------------------------------------------------------------


def _write_inputs(tmp_path, world):
    obs = world.observe(depth=False)
    image = tmp_path / "photo.png"
    cv2.imwrite(str(image), cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR))
    yaml = tmp_path / "camera.yaml"
    fs = cv2.FileStorage(str(yaml), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", obs.intrinsics.width)
    fs.write("image_height", obs.intrinsics.height)
    fs.write("camera_matrix", obs.intrinsics.K)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()
    layout = tmp_path / "table.toml"
    layout.write_text(
        'dictionary = "DICT_4X4_50"\nsize = 0.05\nreference_id = 0\n'
        + "".join(f"[[markers]]\nid = {m.id}\npos = {m.position.tolist()}\n" for m in world.markers.markers)
    )
    return obs, image, yaml, layout


def _parse(argv):
    parser = argparse.ArgumentParser(prog="apvlm")
    add_overlay_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_overlay_command_on_a_rendered_photo(tmp_path, world, capsys) -> None:
    obs, image, yaml, layout = _write_inputs(tmp_path, world)
    out = tmp_path / "out" / "overlay.png"
    args = _parse(["overlay", str(image), "--intrinsics", str(yaml), "--markers", str(layout), "--out", str(out)])
    assert args.func is overlay_command
    assert overlay_command(args) == 0
    written = cv2.imread(str(out))
    assert written.shape == obs.rgb.shape and (written != cv2.imread(str(image))).any()
    assert "markers [0, 3, 4]" in capsys.readouterr().out
    # The same grid as the library draws with the simulator's own intrinsics.
    expected = EnhancedObserver(world.markers, grid_spec("3D")).observe(obs.rgb, obs.intrinsics, None).image
    assert np.abs(written[..., ::-1].astype(int) - expected.astype(int)).max() <= 1
    out2 = tmp_path / "plain.png"
    args = _parse(
        ["overlay", str(image), "--intrinsics", str(yaml), "--markers", str(layout), "--grid", "2D", "--no-labels",
         "--out", str(out2)]
    )
    assert overlay_command(args) == 0 and out2.is_file()


def test_overlay_command_errors(tmp_path, world) -> None:
    obs, image, yaml, layout = _write_inputs(tmp_path, world)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640, 3), 200, np.uint8))
    args = _parse(["overlay", str(blank), "--intrinsics", str(yaml), "--markers", str(layout), "--out", str(tmp_path / "o.png")])
    with pytest.raises(NoMarkerError, match="no marker"):
        overlay_command(args)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"fx": 600, "fy": 600, "cx": 320}))
    args = _parse(["overlay", str(image), "--intrinsics", str(bad), "--markers", str(layout), "--out", str(tmp_path / "o.png")])
    with pytest.raises(IntrinsicsError, match=r"bad\.json: field 'camera_matrix'"):
        overlay_command(args)


def test_load_intrinsics_forms(tmp_path) -> None:
    K = [[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]]
    forms = {
        "a.json": {"camera_matrix": K, "distortion_coefficients": [0.1, 0, 0, 0, 0], "image_width": 640, "image_height": 480},
        "b.json": {"camera_matrix": {"rows": 3, "cols": 3, "data": sum(K, [])}, "image_width": 640, "image_height": 480},
        "c.json": {"fx": 600, "fy": 610, "cx": 320, "cy": 240, "width": 640, "height": 480},
    }
    for name, doc in forms.items():
        (tmp_path / name).write_text(json.dumps(doc))
        intr = load_intrinsics(tmp_path / name)
        assert (intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height) == (600, 610, 320, 240, 640, 480)
    assert load_intrinsics(tmp_path / "a.json").dist[0] == pytest.approx(0.1)
    ros = tmp_path / "ros.yaml"  # ROS camera_info style: plain maps, no !!opencv-matrix tag
    ros.write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [600, 0, 320, 0, 610, 240, 0, 0, 1]\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
        "  data: [0.1, 0, 0, 0, 0]\n"
    )
    intr = load_intrinsics(ros)
    assert (intr.fx, intr.fy, intr.width, intr.dist[0]) == (600, 610, 640, pytest.approx(0.1))
    with pytest.raises(IntrinsicsError, match="image_width"):
        load_intrinsics(tmp_path / "a.json", image_size=(1280, 720))
    with pytest.raises(IntrinsicsError, match="not found"):
        load_intrinsics(tmp_path / "missing.yaml")
    (tmp_path / "k.json").write_text(json.dumps({"camera_matrix": [1, 2, 3], "image_width": 1, "image_height": 1}))
    with pytest.raises(IntrinsicsError, match="'camera_matrix': expected 3x3"):
        load_intrinsics(tmp_path / "k.json")
