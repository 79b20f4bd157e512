import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from apvlm.core.geometry import (
    euler_xyz_to_matrix,
    invert_transform,
    look_at_rotation,
    look_down_rotation,
    make_transform,
    matrix_to_quat,
    path_length,
    quat_to_matrix,
    rotation_angle,
    slerp,
)

angles = st.lists(st.floats(-np.pi, np.pi, allow_nan=False), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(angles)
def test_quaternion_round_trip(euler):
    R = euler_xyz_to_matrix(euler)
    assert np.allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-9)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_rotation_angle_ignores_quaternion_sign():
    q = matrix_to_quat(euler_xyz_to_matrix([0.3, -0.2, 1.0]))
    assert rotation_angle(quat_to_matrix(q), quat_to_matrix(-q)) < 1e-6
    assert np.isclose(rotation_angle(np.eye(3), euler_xyz_to_matrix([0.0, 0.0, np.deg2rad(35)])), np.deg2rad(35))


def test_look_down_points_the_optical_axis_down_with_image_top_away_from_robot():
    R = look_down_rotation()
    assert np.allclose(R[:, 2], [0, 0, -1])
    assert np.allclose(-R[:, 1], [0, 1, 0])  # image up = camera -y = base +y
    tilted = look_down_rotation(rot_x_rad=np.deg2rad(35))
    assert np.isclose(rotation_angle(R, tilted), np.deg2rad(35))
    assert tilted[1, 2] > 0  # tilted towards +y


def test_look_at_sees_the_target_on_the_optical_axis():
    eye, target = np.array([0.2, -0.3, 0.5]), np.array([0.0, 0.4, 0.1])
    R = look_at_rotation(eye, target)
    direction = (target - eye) / np.linalg.norm(target - eye)
    assert np.allclose(R[:, 2], direction)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
    assert R[2, 1] < 0  # image down has a downward component: base +z appears at the top


def test_transform_inverse_and_path_length():
    T = make_transform(euler_xyz_to_matrix([0.1, 0.2, 0.3]), [1.0, -2.0, 0.5])
    assert np.allclose(T @ invert_transform(T), np.eye(4))
    assert path_length(np.zeros((0, 3))) == 0.0
    assert path_length(np.zeros((1, 3))) == 0.0
    assert np.isclose(path_length(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1]])), 6.0)


@settings(max_examples=60, deadline=None)
@given(angles, angles, st.floats(0.0, 1.0))
def test_slerp_turns_a_fraction_of_the_shorter_way_about_one_axis(a, b, s):
    R_0, R_1 = euler_xyz_to_matrix(a), euler_xyz_to_matrix(b)
    total = rotation_angle(R_0, R_1)
    R = slerp(R_0, R_1, s)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(rotation_angle(R_0, R), s * total, atol=1e-7)
    assert np.isclose(rotation_angle(R, R_1), (1.0 - s) * total, atol=1e-7)  # on the arc between them
    assert np.allclose(slerp(R_0, R_1, 0.0), R_0, atol=1e-12) and np.allclose(slerp(R_0, R_1, 1.0), R_1, atol=1e-9)
