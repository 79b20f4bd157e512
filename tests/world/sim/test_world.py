import warnings

import cv2
import mujoco
import numpy as np
import pytest

from apvlm.core.geometry import look_at_rotation, look_down_rotation, make_transform, rotation_angle
from apvlm.core.scene import load_scene
from apvlm.perception.camera import project_points
from apvlm.world.sim.world import SimWorld

PAPER_SCENES = ["tin_upright", "mug_inclined", "golfball_mug", "strawberry_cup", "lego_cup_inclined"]
ROBOTS = ["panda", "fr3", "ur5e", "ur5"]
# The ur5 (the paper's Exp1 arm) only with Exp1's scenes, which Table I runs on it: every other
# scene on it would add a minute to the suite for an arm the paper never put there.
SCENE_ROBOTS = [(name, robot) for name in PAPER_SCENES for robot in ROBOTS if robot != "ur5"] + [
    ("tin_upright", "ur5"),
    ("mug_inclined", "ur5"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "robot"), SCENE_ROBOTS)
def test_scene_builds_without_mujoco_warnings(name, robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        world = SimWorld(load_scene(name), robot, seed=1)
    try:
        mujoco.mj_step(world.model, world.data)
        assert sum(w.number for w in world.data.warning) == 0
        assert world.planner.contacts(world.q) == [], "home configuration must be collision-free"
    finally:
        world.close()


@pytest.mark.slow
def test_same_seed_same_scene_other_seed_jittered(world_factory):
    a, b = world_factory("golfball_mug", seed=5), SimWorld(load_scene("golfball_mug"), "panda", seed=5)
    c = world_factory("golfball_mug", seed=6)
    try:
        assert np.array_equal(a.model.body_pos, b.model.body_pos)
        assert np.array_equal(a.model.body_quat, b.model.body_quat)
        assert not np.allclose(a.model.body_pos, c.model.body_pos)
        assert np.array_equal(a.observe().rgb, b.observe().rgb)
    finally:
        b.close()


def test_projection_matches_the_renderer_on_marker_corners(world_factory):
    world = world_factory("tin_upright")
    layout = world.markers
    detector = cv2.aruco.ArucoDetector(layout.aruco_dictionary(), cv2.aruco.DetectorParameters())
    views = [
        world.T_base_home,
        make_transform(look_at_rotation([0.35, -0.05, 0.55], [0.0, 0.4, 0.0]), [0.35, -0.05, 0.55]),
    ]
    checked = 0
    for T in views:
        rgb = world.render_view(T).rgb
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = detector.detectMarkers(gray)
        assert ids is not None and len(ids) >= 3
        half = layout.size / 2
        local = np.array([[-half, half, 0, 1], [half, half, 0, 1], [half, -half, 0, 1], [-half, -half, 0, 1]])
        for c, marker_id in zip(corners, ids.ravel()):
            found = cv2.cornerSubPix(
                gray,
                c.reshape(-1, 1, 2).astype(np.float32),
                (3, 3),
                (-1, -1),
                (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3),
            ).reshape(-1, 2)
            true = (layout.by_id(int(marker_id)).T_base_marker @ local.T).T[:, :3]
            uv, _, in_image = project_points(true, T, world.intrinsics)
            assert in_image.all()
            error = np.linalg.norm(found - uv, axis=1)
            assert error.max() < 1.0, f"marker {marker_id}: corners off by {error.round(2)} px"
            checked += 1
    assert checked >= 8


def test_projection_matches_segmentation_centroid(world_factory):
    world = world_factory("golfball_mug")
    ball = world.placement.by_name("ball")
    centre = ball.T_base_obj[:3, 3] + ball.T_base_obj[:3, 2] * ball.shape.half_height
    eye = centre + np.array([0.0, 0.0, 0.3])
    T = make_transform(look_down_rotation(), eye)
    bodies = world.renderer.body_ids(world.data, T)
    v, u = np.nonzero(bodies == world.built.object_bodies["ball"])
    uv, _, _ = project_points(centre[None], T, world.intrinsics)
    assert np.hypot(u.mean() - uv[0, 0], v.mean() - uv[0, 1]) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize(("name", "robot"), SCENE_ROBOTS)
def test_home_hides_the_target_and_the_goal_view_shows_it(world_factory, name, robot):
    world = world_factory(name, robot)
    # IK reached the home view precisely
    T = world.T_base_cam
    assert np.linalg.norm(T[:3, 3] - world.T_base_home[:3, 3]) < 1e-3
    assert np.rad2deg(rotation_angle(T[:3, :3], world.T_base_home[:3, :3])) < 0.5
    assert world.target_pixels() < world.answerable_pixels
    assert not world.target_identifiable()
    motion = world.move_camera(world.T_base_goal)
    assert motion.ok, motion.reason
    T = world.T_base_cam
    assert np.linalg.norm(T[:3, 3] - world.T_base_goal[:3, 3]) < 1e-3
    assert np.rad2deg(rotation_angle(T[:3, :3], world.T_base_goal[:3, :3])) < 0.5
    assert world.target_identifiable(), f"{world.target_pixels()} px < {world.answerable_pixels}"
    # the executed path is recorded: it starts at home, ends at the goal, and took time
    assert np.allclose(motion.camera_path[0], world.T_base_home[:3, 3], atol=1e-3)
    assert np.allclose(motion.camera_path[-1], world.T_base_goal[:3, 3], atol=1e-3)
    # no shorter than the straight line between its ends (which lie within IK tolerance of home and goal)
    assert motion.length >= np.linalg.norm(motion.camera_path[-1] - motion.camera_path[0]) - 1e-9
    assert motion.duration > 0
    assert world.go_home().ok
    assert np.allclose(world.T_base_cam, world.T_base_home, atol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_goal_of_a_jittered_trial_is_reachable(world_factory, robot):
    world = world_factory("mug_inclined", robot, seed=11)
    motion = world.move_camera(world.T_base_goal)
    assert motion.ok, motion.reason
    assert world.target_identifiable()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_unsafe_targets_are_refused_and_the_arm_does_not_move(world_factory, robot):
    world = world_factory("tin_upright", robot)
    world.move_camera(world.T_base_home)
    q = world.q
    under_table = make_transform(look_down_rotation(), [0.0, 0.45, -0.05])
    motion = world.move_camera(under_table)
    assert not motion.ok and motion.reason.startswith("outside workspace")
    # under the table top (planned directly, past the bounds check): the arm would sink into it
    on_table = make_transform(look_down_rotation(), [0.0, 0.45, -0.01])
    plan = world.plan_camera(on_table)
    assert not plan.ok and "table" in plan.reason
    # inside the tin
    tin = world.placement.by_name("tin").T_base_obj[:3, 3]
    inside = make_transform(look_down_rotation(), tin + [0.0, 0.0, 0.08])
    motion = world.move_camera(inside)
    assert not motion.ok and motion.reason.startswith("collision") and "tin" in motion.reason
    far = make_transform(look_down_rotation(), [0.0, 0.75, 0.9])
    motion = world.move_camera(far)
    assert not motion.ok and motion.reason == "unreachable"
    assert np.array_equal(world.q, q)
    assert motion.camera_path.shape == (0, 3) and motion.length == 0.0


def test_observation_carries_depth_pose_and_intrinsics(world_factory):
    world = world_factory("tin_upright")
    world.move_camera(world.T_base_home)
    assert world.observe().depth is None, "depth is rendered only when asked for"
    obs = world.observe(depth=True)
    assert obs.rgb.shape == (480, 640, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth is not None and obs.depth.shape == (480, 640)
    # looking straight down from 0.8 m at the bare table near the image centre
    centre_depth = obs.depth[240, 320]
    assert abs(centre_depth - 0.8) < 0.01
    assert np.allclose(obs.T_base_cam, world.T_base_home, atol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_the_approach_runs_from_the_ready_keyframe_to_home_and_moves_nothing(world_factory, robot):
    world = world_factory("tin_upright", robot, seed=0)
    q_before = world.q
    path = world.approach_path()
    assert np.array_equal(world.q, q_before)  # planned, not executed
    assert np.allclose(path[0], world.planner.camera_pose(world.q_ready)[:3, 3], atol=1e-6)
    assert np.linalg.norm(path[-1] - world.T_base_home[:3, 3]) < 1e-3
    assert np.allclose(world.q_ready[world.built.qpos_ids], world.model.key_qpos[0][world.built.qpos_ids])
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert length > 0.1  # the keyframe is not the home view
    assert np.array_equal(world.approach_path(), path)  # kept: the same path every time


@pytest.mark.slow
def test_the_methods_of_a_trial_plan_its_approach_once_per_process(world_factory):
    path = world_factory("tin_upright", "ur5e", seed=2).approach_path()
    again = SimWorld(load_scene("tin_upright"), "ur5e", seed=2)  # another episode of the trial
    other = SimWorld(load_scene("tin_upright"), "ur5e", seed=3)
    try:
        planned = []
        for world in (again, other):
            plan = world.planner.plan
            world.planner.plan = lambda *args, plan=plan, **kwargs: planned.append(1) or plan(*args, **kwargs)
        assert np.array_equal(again.approach_path(), path) and planned == []
        other.approach_path()
        assert planned == [1]  # another trial: planned
    finally:
        again.close()
        other.close()


@pytest.mark.slow
def test_a_count_querys_group_covers_n_times_its_least_visible_members_pixels(tmp_path):
    path = tmp_path / "marbles.toml"
    path.write_text(
        'name = "marbles"\nquery = "How many marbles are in the mug?"\nquery_kind = "count"\n'
        '[[objects]]\nname = "mug"\nkind = "coffee_mug"\npos = [0.15, 0.52, 0.0]\neuler_deg = [-50.0, 0.0, 0.0]\n'
        + "".join(
            f'[[objects]]\nname = "{n}"\nkind = "{k}"\ninside = "mug"\ntarget = {str(n == "m1").lower()}\n'
            for n, k in [("m1", "marble"), ("m2", "marble"), ("m3", "marble"), ("die", "die")]
        )
    )
    scene = load_scene(path)
    assert scene.target_group == ("m1", "m2", "m3")
    with SimWorld(scene, "panda") as world:
        into_the_mug = world.T_base_goal  # derived: out of the mug's opening, looking at the marbles
        seen = world.visible_pixels(into_the_mug)
        least = min(seen[n] for n in scene.target_group)
        assert least > 0 and seen["die"] > 0
        assert world.target_pixels(into_the_mug) == 3 * least
        coarse = world.target_pixels(into_the_mug, downscale=4)
        assert abs(coarse - 3 * least) < 0.3 * 3 * least
        home = world.visible_pixels()
        assert world.target_pixels() == 3 * min(home[n] for n in scene.target_group)
        assert world.target_identifiable(into_the_mug) == (3 * least >= world.answerable_pixels)
