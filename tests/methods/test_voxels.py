"""The voxel map: fusion of synthetic depth images and ray casting through hand-made maps."""

import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.methods.voxels import FREE, OCCUPIED, UNKNOWN, Box, VoxelMap, VoxelMapError, ray_box_interval
from apvlm.perception.camera import Intrinsics

K = Intrinsics.from_fovy(width=64, height=48, fovy_deg=42.5)


def _plane_depth(height_above: float) -> np.ndarray:
    """Depth (along the optical axis) of a horizontal plane ``height_above`` m below a down-looking camera."""
    return np.full((K.height, K.width), height_above, dtype=np.float32)


def _map(**kw) -> VoxelMap:
    return VoxelMap(Box((-0.2, -0.2, 0.0), (0.2, 0.2, 0.3)), voxel_size=0.01, **kw)


def test_table_seen_from_above_is_free_not_occupied():
    m = _map()
    T = make_transform(look_down_rotation(), [0.0, 0.0, 0.5])
    m.integrate(_plane_depth(0.5), T, K, stride=1)
    states = m.states()
    # straight below the camera every layer down to the table's is free; the table is no obstacle
    column = states[20, 20, :]
    assert np.all(column == FREE)
    assert not np.any(states == OCCUPIED)
    # the frustum at the table is ~0.39 x 0.29 m: the map's corners at table level stay unknown
    assert states[0, 0, 0] == UNKNOWN and states[-1, -1, 0] == UNKNOWN


def test_a_surface_is_occupied_and_what_it_hides_unknown():
    m = _map()
    T = make_transform(look_down_rotation(), [0.0, 0.0, 0.5])
    m.integrate(_plane_depth(0.395), T, K, stride=1)  # a shelf at z = 0.105
    s = m.state_at(np.array([[0.0, 0.0, 0.2], [0.0, 0.0, 0.105], [0.0, 0.0, 0.05]]))
    assert s.tolist() == [FREE, OCCUPIED, UNKNOWN]


def test_log_odds_let_a_cell_change_its_mind():
    m = _map()
    T = make_transform(look_down_rotation(), [0.0, 0.0, 0.5])
    shelf = np.array([[0.0, 0.0, 0.105]])
    m.integrate(_plane_depth(0.395), T, K, stride=1)
    assert m.state_at(shelf)[0] == OCCUPIED
    for _ in range(4):  # the shelf is gone: the table is seen through it
        m.integrate(_plane_depth(0.5), T, K, stride=1)
    assert m.state_at(shelf)[0] == FREE
    assert m.log_odds.min() >= m.log_odds_clamp[0]


def test_no_return_beyond_range_frees_space_but_marks_nothing():
    m = _map(max_range=0.3)
    T = make_transform(look_down_rotation(), [0.0, 0.0, 0.5])
    depth = _plane_depth(0.0)  # 0: no return
    m.integrate(depth, T, K, stride=1)
    assert not np.any(m.states() == OCCUPIED)
    assert m.state_at(np.array([[0.0, 0.0, 0.25]]))[0] == FREE  # within 0.3 m of the camera
    assert m.state_at(np.array([[0.0, 0.0, 0.1]]))[0] == UNKNOWN


def test_ray_box_interval():
    box = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    o = np.array([[-1.0, 0.5, 0.5], [0.5, 0.5, 0.5], [-1.0, 2.0, 0.5], [2.0, 0.5, 0.5]])
    d = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    t_in, t_out = ray_box_interval(o, d, box)
    assert t_in[0] == pytest.approx(1.0) and t_out[0] == pytest.approx(2.0)
    assert t_in[1] == 0.0 and t_out[1] == pytest.approx(0.5)  # starts inside
    assert t_out[2] <= t_in[2]  # passes beside
    assert t_out[3] <= t_in[3]  # box behind


def _hand_map() -> tuple[VoxelMap, Box]:
    """Everything free but an unknown 4-cell cube (the region) behind an occupied wall on its -x side."""
    m = _map()
    m.observed[:] = True
    m.log_odds[:] = -1.0
    roi = Box((0.0, 0.0, 0.1), (0.04, 0.04, 0.14))
    i, j, k = m.cell_index(np.array([[0.005, 0.005, 0.105]]))[0][0]
    m.observed[i : i + 4, j : j + 4, k : k + 4] = False
    m.log_odds[i - 3, :, :] = 2.0  # a wall in the plane x = -0.03 m
    return m, roi


def test_gain_counts_distinct_unknown_cells_and_walls_block():
    m, roi = _hand_map()
    assert int(m.cells_in(roi).size) == 64
    centre = roi.centre
    origins, dirs, far = [], [], []
    for start in (np.array([0.15, 0.02, 0.12]), np.array([-0.15, 0.02, 0.12])):  # open side, wall side
        origins.append(start)
        targets = centre + np.array(
            [[0.0, dy, dz] for dy in np.linspace(-0.015, 0.015, 4) for dz in np.linspace(-0.015, 0.015, 4)]
        )
        d = targets - start
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        dirs.append(d)
        far.append(ray_box_interval(start[None], d, roi)[1])
    gains = m.count_revealed(np.array(origins), np.array(dirs), np.array(far), roi=roi)
    # from +x the 16 rays run through all 4 layers of the cube: 64 distinct cells, each once
    assert gains.tolist() == [64, 0]
    # the same rays twice reveal nothing more; no rays reveal nothing
    twice = m.count_revealed(
        np.array(origins[:1]), np.concatenate([dirs[0], dirs[0]])[None], np.concatenate([far[0], far[0]])[None], roi=roi
    )
    assert twice.tolist() == [64]
    unused = m.count_revealed(np.zeros((1, 3)), np.ones((1, 2, 3)) / np.sqrt(3), np.zeros((1, 2)), roi=roi)
    assert unused.tolist() == [0]


def test_gain_is_the_same_in_small_chunks():
    m, roi = _hand_map()
    start = np.array([0.15, 0.02, 0.12])
    d = roi.centre - start
    d = np.repeat((d / np.linalg.norm(d))[None], 5, axis=0)
    far = np.full(5, 0.2)
    big = m.count_revealed(start[None], d[None], far[None], roi=roi)
    small = m.count_revealed(start[None], d[None], far[None], roi=roi, max_samples=10)
    assert big.tolist() == small.tolist() and big[0] > 0


def test_bad_arguments_are_apvlm_errors():
    with pytest.raises(VoxelMapError) as info:
        Box((0.0, 0.0, 0.0), (0.0, 1.0, 1.0))
    assert isinstance(info.value, ApvlmError)
    with pytest.raises(VoxelMapError):
        VoxelMap(Box((0, 0, 0), (1, 1, 1)), voxel_size=0.0)
    m = _map()
    with pytest.raises(VoxelMapError, match="depth is"):
        m.integrate(np.zeros((3, 3)), np.eye(4), K)
    with pytest.raises(VoxelMapError, match="without one"):  # an observation made without depth
        m.integrate(None, np.eye(4), K)
    with pytest.raises(VoxelMapError, match="must be"):
        m.count_revealed(np.zeros((2, 3)), np.zeros((1, 4, 3)), np.zeros((1, 4)), roi=Box((0, 0, 0), (1, 1, 1)))
