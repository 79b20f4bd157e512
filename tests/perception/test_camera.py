import numpy as np

from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.perception.camera import R_MJCAM_CV, Intrinsics, mujoco_to_opencv, opencv_to_mujoco, project_points


def test_intrinsics_from_fovy_match_realsense_numbers():
    K = Intrinsics.from_fovy(width=640, height=480, fovy_deg=42.5)
    assert 600 < K.fx < 630 and K.fx == K.fy
    assert np.isclose(K.fovy_deg, 42.5)
    assert (K.cx, K.cy) == (319.5, 239.5)


def test_axis_change_round_trips():
    R = look_down_rotation(rot_x_rad=0.4)
    assert np.allclose(mujoco_to_opencv(opencv_to_mujoco(R)), R)
    assert np.allclose(R_MJCAM_CV @ R_MJCAM_CV, np.eye(3))


def test_projection_reports_points_behind_and_outside():
    K = Intrinsics.from_fovy(width=640, height=480, fovy_deg=45)
    T = make_transform(look_down_rotation(), [0.0, 0.0, 1.0])
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [5.0, 0.0, 0.0]])
    uv, in_front, in_image = project_points(points, T, K)
    assert np.allclose(uv[0], [K.cx, K.cy])
    assert in_front.tolist() == [True, False, True]
    assert in_image.tolist() == [True, False, False]
    assert np.isnan(uv[1]).all()
