"""Pose: the one conversion between a (4, 4) transform and the records' position + quaternion."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.records.pose import Pose


def test_matrix_round_trip_within_the_rounding():
    T = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(35), rot_y_rad=np.deg2rad(-35)), [0.1, -0.2, 0.45])
    pose = Pose.from_matrix(T)
    assert np.allclose(pose.matrix(), T, atol=1e-5)
    assert Pose.from_matrix(pose.matrix()) == pose
    assert np.allclose(pose.forward(), T[:3, 2], atol=1e-5)


def test_home_view_looks_straight_down_and_serialises_as_lists():
    pose = Pose.from_matrix(make_transform(look_down_rotation(), [-0.1, 0.3, 0.8]))
    assert pose.forward() == pytest.approx([0.0, 0.0, -1.0])
    assert pose.model_dump(mode="json") == {"position": [-0.1, 0.3, 0.8], "quat_wxyz": [0.0, 1.0, 0.0, 0.0]}


def test_a_pose_has_exactly_three_and_four_numbers():
    with pytest.raises(ValueError):
        Pose(position=(0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0))
