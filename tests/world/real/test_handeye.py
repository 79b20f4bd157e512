"""Hand-eye calibration against the simulator: a camera mounted off the default is recovered."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from apvlm.core.geometry import make_transform, rotation_angle
from apvlm.core.scene import load_scene
from apvlm.world.real.handeye import (
    HandEye,
    HandEyeError,
    board_centre,
    board_pose,
    collect_handeye,
    handeye_poses,
    load_handeye,
    load_poses,
    pose_spread,
    solve_handeye,
    write_handeye,
    write_poses,
)
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld

# A mount unlike the panda's default (0.06, 0, 0.03) / (0, 0, 90): shifted and tilted.
MOUNT = CameraConfig(mount_pos=(0.05, -0.02, 0.045), mount_euler_deg=(6.0, -4.0, 84.0))


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation [mm], rotation [deg]) between two poses."""
    mm = 1000.0 * float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    return mm, float(np.rad2deg(rotation_angle(T_a[:3, :3], T_b[:3, :3])))


@pytest.fixture(scope="module")
def rehearsal():
    """The world, its true mount, and the samples of 15 poses (rendering them takes ~8 s)."""
    world = SimWorld(load_scene("golfball_mug"), "panda", camera=MOUNT)
    centre = board_centre(world.markers)
    poses = handeye_poses(16, centre=centre, distance=0.8, tilt_deg=(10.0, 30.0), azimuth_deg=(-200.0, 20.0))
    collection = collect_handeye(world, poses, settle_s=0.0)
    yield world, collection, centre
    world.close()


def samples_15(collection):
    assert len(collection.samples) >= 15, collection.skipped
    return collection.samples[:15]


@pytest.mark.slow
def test_the_sim_flange_pose_and_mount_give_the_camera_pose(rehearsal):
    world, _, _ = rehearsal
    np.testing.assert_allclose(world.flange_pose() @ world.T_flange_cam, world.T_base_cam, atol=1e-9)
    assert pose_error(world.T_flange_cam, make_transform(np.eye(3), [0.06, 0.0, 0.03]))[0] > 10.0  # not the default


@pytest.mark.slow
def test_board_poses_match_the_true_camera_pose(rehearsal):
    world, collection, _ = rehearsal
    samples = samples_15(collection)
    # the planner does not keep the arm out of its camera's view: at some poses a link hides
    # part of the board (3 of these 15, since IK is closed-form)
    seen = [s for s in samples if s.n_markers >= 3]
    assert len(seen) >= 12, [(s.index, s.n_markers) for s in samples]
    for sample in seen:
        assert sample.reprojection_px < 1.0
        T_cam_board_true = np.linalg.inv(sample.T_base_flange @ world.T_flange_cam)  # the board frame is the base
        mm, deg = pose_error(sample.T_cam_board, T_cam_board_true)
        assert mm < 3.0 and deg < 0.2, (sample.index, mm, deg)


@pytest.mark.slow
def test_the_solver_recovers_the_mount_within_2mm_and_half_a_degree(rehearsal):
    world, collection, centre = rehearsal
    samples = samples_15(collection)
    solution = solve_handeye([s.T_base_flange for s in samples], [s.T_cam_board for s in samples], centre=centre)
    assert solution.n_poses == 15
    assert [r.method for r in solution.results] == ["tsai", "park", "horaud", "andreff", "daniilidis"]
    mm, deg = pose_error(solution.T_flange_cam, world.T_flange_cam)
    assert mm < 2.0 and deg < 0.5, (solution.method, mm, deg)
    chosen = solution.chosen
    assert chosen.T_flange_cam is solution.T_flange_cam
    # The chosen method is the most consistent, and consistency is sub-millimetre here.
    solved = [r for r in solution.results if r.T_flange_cam is not None]
    assert chosen.score(0.25) == min(r.score(0.25) for r in solved)
    assert chosen.translation_mm < 1.0 and chosen.rotation_deg < 0.2
    # The board (the table's layout, in the base frame) comes out where it lies.
    assert pose_error(solution.T_base_board, np.eye(4))[0] < 2.0


@pytest.mark.slow
def test_with_noisy_flange_poses_the_solver_stays_within_3mm_and_1_degree(rehearsal):
    world, collection, centre = rehearsal
    samples = samples_15(collection)
    rng = np.random.default_rng(12)
    noisy = []
    for s in samples:
        rvec = rng.normal(0.0, np.deg2rad(0.2), 3)  # 0.2 deg per axis
        noise = make_transform(cv2.Rodrigues(rvec)[0], rng.normal(0.0, 0.001, 3))  # 1 mm per axis
        noisy.append(s.T_base_flange @ noise)
    solution = solve_handeye(noisy, [s.T_cam_board for s in samples], centre=centre)
    mm, deg = pose_error(solution.T_flange_cam, world.T_flange_cam)
    assert mm < 3.0 and deg < 1.0, (solution.method, mm, deg)
    # The noise shows in the consistency: millimetres, not the noise-free fraction of one.
    assert solution.chosen.translation_mm > 1.0


@pytest.mark.slow
def test_refused_and_blind_poses_are_skipped_with_their_reason(rehearsal):
    world, _, centre = rehearsal
    far = make_transform(np.eye(3), [0.0, 0.4, 3.0])  # outside the workspace bounds
    away = handeye_poses(3, centre=centre, distance=0.8, tilt_deg=(10.0, 30.0), azimuth_deg=(-200.0, 20.0))[0].copy()
    away[:3, :3] = away[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # looking up, at no marker
    seen = []
    collection = collect_handeye(world, [far, away], settle_s=0.0, on_pose=lambda i, item: seen.append(i))
    assert collection.samples == ()
    assert seen == [0, 1]
    reasons = {s.index: s.reason for s in collection.skipped}
    assert reasons[0].startswith("refused: outside workspace")
    assert reasons[1] in {"fewer than 2 markers in view"} or reasons[1].startswith("refused:")


def test_generated_poses_look_at_the_centre_with_varied_rolls():
    centre = np.array([0.0, 0.4, 0.0])
    poses = handeye_poses(15, centre=centre, distance=0.7, tilt_deg=(10.0, 30.0))
    assert len(poses) == 15
    tilts, rolls = [], []
    for T in poses:
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.norm(T[:3, 3] - centre) == pytest.approx(0.7)
        ray = (centre - T[:3, 3]) / 0.7
        assert ray @ T[:3, 2] == pytest.approx(1.0)  # the optical axis hits the centre
        tilts.append(np.rad2deg(np.arccos(-ray[2])))
        x_image = T[:3, 0]
        rolls.append(np.rad2deg(np.arctan2(x_image[1], x_image[0])))
    assert min(tilts) == pytest.approx(10.0) and max(tilts) == pytest.approx(30.0)
    assert np.ptp(rolls) > 90.0  # rotations about the optical axis too
    # Pairwise relative rotations are large (the translation's conditioning).
    angles = [np.rad2deg(rotation_angle(a[:3, :3], b[:3, :3])) for a in poses for b in poses]
    assert np.median(angles) > 30.0
    with pytest.raises(HandEyeError, match="at least 3"):
        handeye_poses(2, centre=centre)


def test_consistency_is_zero_for_agreeing_poses_and_measured_at_the_centre():
    T = make_transform(cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0], [0.1, 0.2, 0.3])
    rms_mm, rms_deg, max_mm, max_deg, T_mean = pose_spread([T, T, T])
    assert rms_mm == pytest.approx(0.0, abs=1e-9) and rms_deg == pytest.approx(0.0, abs=1e-6)
    assert max_mm == pytest.approx(0.0, abs=1e-9) and max_deg == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(T_mean, T, atol=1e-12)
    # Rotations about a point 0.5 m off the origin: no spread there, 0.5 m * angle at the origin.
    c = np.array([0.5, 0.0, 0.0])
    turns = [
        make_transform(cv2.Rodrigues(np.array([0.0, 0.0, a]))[0], c) @ make_transform(np.eye(3), -c)
        for a in (-0.01, 0.01)
    ]
    assert pose_spread(turns, c)[0] == pytest.approx(0.0, abs=1e-9)
    assert pose_spread(turns)[0] == pytest.approx(5.0, rel=1e-3)
    assert pose_spread(turns)[1] == pytest.approx(np.rad2deg(0.01), rel=1e-6)


def test_the_solver_needs_three_pairs():
    with pytest.raises(HandEyeError, match="at least 3 poses"):
        solve_handeye([np.eye(4)] * 2, [np.eye(4)] * 2)
    with pytest.raises(HandEyeError, match="in pairs"):
        solve_handeye([np.eye(4)] * 3, [np.eye(4)] * 4)


def test_no_board_in_a_blank_image():
    world_layout = __import__("apvlm.perception.marker_layout", fromlist=["default_layout"]).default_layout()
    from apvlm.perception.camera import Intrinsics

    intrinsics = Intrinsics.from_fovy(width=640, height=480, fovy_deg=42.5)
    assert board_pose(np.full((480, 640, 3), 200, np.uint8), world_layout, intrinsics) is None


# -- the file -----------------------------------------------------------------------------------

X = make_transform(cv2.Rodrigues(np.array([0.1, -0.2, 1.5]))[0], [0.05, -0.02, 0.045])


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_a_handeye_file_round_trips(tmp_path, suffix):
    handeye = HandEye(
        T_flange_cam=X,
        method="park",
        n_poses=15,
        consistency_mm=0.25,
        consistency_deg=0.04,
        robot="panda",
        driver="franky",
        camera="realsense",
        date="2026-12-17T03:30:00+00:00",
    )
    path = tmp_path / f"handeye{suffix}"
    write_handeye(path, handeye)
    back = load_handeye(path)
    np.testing.assert_array_equal(back.T_flange_cam, X)  # full precision
    assert (back.method, back.n_poses, back.consistency_mm, back.consistency_deg) == ("park", 15, 0.25, 0.04)
    assert (back.robot, back.driver, back.camera, back.date) == ("panda", "franky", "realsense", handeye.date)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_a_measured_mount_needs_only_the_transform(tmp_path):
    path = tmp_path / "handeye.toml"
    path.write_text("T_flange_cam = [[1,0,0,0.06],[0,1,0,0],[0,0,1,0.03],[0,0,0,1]]\n")
    handeye = load_handeye(path)
    assert handeye.method == "manual" and handeye.n_poses is None
    np.testing.assert_array_equal(handeye.T_flange_cam[:3, 3], [0.06, 0.0, 0.03])


GOOD = "[[1,0,0,0.06],[0,1,0,0],[0,0,1,0.03],[0,0,0,1]]"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("method = 'park'\n", "field 'T_flange_cam': missing"),
        (
            "T_flange_cam = [[1,0,0],[0,1,0],[0,0,1]]\n",
            r"field 'T_flange_cam': expected 4 rows of 4 numbers, got shape \(3, 3\)",
        ),
        ("T_flange_cam = [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n", "field 'T_flange_cam': the rotation"),
        (
            "T_flange_cam = [[1,0,0,60],[0,1,0,0],[0,0,1,30],[0,0,0,1]]\n",
            "field 'T_flange_cam': .* translations are in metres",
        ),
        ("T_flange_cam = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]\n", "field 'T_flange_cam': the last row"),
        (f"T_flange_cam = {GOOD}\nmethod = 'magic'\n", "field 'method': 'magic' is not one of"),
        (f"T_flange_cam = {GOOD}\nn_poses = -1\n", "field 'n_poses'"),
        (f"T_flange_cam = {GOOD}\nconsistency_mm = 'small'\n", "field 'consistency_mm'"),
        (f"T_flange_cam = {GOOD}\ndate = 'yesterday'\n", "field 'date'"),
        (f"T_flange_cam = {GOOD}\nrobot = 5\n", "field 'robot': expected a string"),
        (f"T_flange_cam = {GOOD}\nT_cam_flange = 1\n", "field 'T_cam_flange': unknown field"),
        ("T_flange_cam = [\n", "not valid TOML"),
    ],
)
def test_a_bad_field_is_named_in_one_line(tmp_path, text, message):
    path = tmp_path / "handeye.toml"
    path.write_text(text)
    with pytest.raises(HandEyeError, match=message) as info:
        load_handeye(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value).strip() or "TOML" in str(info.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(HandEyeError, match="cannot read the hand-eye file"):
        load_handeye(tmp_path / "nope.toml")


def test_taught_poses_are_read_from_a_file(tmp_path):
    path = tmp_path / "poses.json"
    path.write_text('{"poses": [' + GOOD + ", " + GOOD + "]}")
    poses = load_poses(path)
    assert len(poses) == 2 and poses[0][0, 3] == 0.06
    path.write_text('{"poses": [[[1, 0], [0, 1]]]}')
    with pytest.raises(HandEyeError, match=r"field 'poses\[0\]'"):
        load_poses(path)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_taught_poses_round_trip_through_their_file(tmp_path, suffix):
    poses = handeye_poses(4, centre=[0.5, 0.1, 0.0], distance=0.7)
    poses[0][:3, 3] = [1.0 / 3.0, -2e-9, 12.5]  # digits that a short format would lose
    path = tmp_path / f"poses{suffix}"
    write_poses(path, poses)
    back = load_poses(path)
    assert len(back) == 4
    for T, T_back in zip(poses, back):
        np.testing.assert_array_equal(T_back, T)  # full precision
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left
    write_poses(path, back[:1])  # rewritten whole
    assert len(load_poses(path)) == 1
