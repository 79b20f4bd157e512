"""The closed-form IK: every solution reaches the target, within the limits, the pose's own included."""

import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.world.sim.analytic_ik import ACCURACY, URIK, FrankaIK, arm_ik

ROBOTS = ["panda", "fr3", "ur5e", "ur5"]


def _random_arms(ik, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(ik.chain.lower, ik.chain.upper, size=(n, len(ik.chain.lower)))


def _target(ik, arm: np.ndarray) -> np.ndarray:
    R, t = ik.chain.pose(arm)
    return make_transform(R[0], t[0])


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_chain_moves_the_camera_as_mujoco_does(world_factory, robot):
    planner = world_factory("tin_upright", robot).planner
    ik = planner._ik
    for arm in _random_arms(ik, 20, seed=1):
        q = planner.home_q.copy()
        q[planner.built.qpos_ids] = arm
        assert np.allclose(_target(ik, arm), planner.camera_pose(q), atol=1e-9, rtol=0.0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_solution_reaches_the_target_within_the_limits_and_the_pose_own_configuration_is_one(
    world_factory, robot
):
    ik = world_factory("tin_upright", robot).planner._ik
    counts = []
    for arm in _random_arms(ik, 40, seed=2):
        T = _target(ik, arm)
        solutions = ik.solve(T, arm)  # the Franka's grid with the reference's joint 7 added
        assert np.min(np.max(np.abs(solutions - arm), axis=1)) < 1e-9
        R, t = ik.chain.pose(solutions)
        assert np.max(np.linalg.norm(t - T[:3, 3], axis=1)) < 1e-9
        assert np.max(np.abs(R - T[:3, :3])) < 1e-9
        assert np.all(solutions >= ik.chain.lower - 1e-12) and np.all(solutions <= ik.chain.upper + 1e-12)
        counts.append(len(solutions))
    if isinstance(ik, URIK):
        assert max(counts) <= 8 and np.mean(counts) > 4  # most poses are reached by several branches
    else:
        assert np.mean(counts) > 100  # a branch is a curve over joint 7: many samples each


@pytest.mark.parametrize("robot", ["panda", "fr3"])
def test_the_franka_grid_alone_finds_the_pose_own_branch_at_the_samples_around_its_joint_7(world_factory, robot):
    ik = world_factory("tin_upright", robot).planner._ik
    assert isinstance(ik, FrankaIK)
    step = float(np.max(np.diff(ik.q7_grid)))
    assert step <= np.deg2rad(1.0) + 1e-12
    near = 0
    arms = _random_arms(ik, 40, seed=3)
    for arm in arms:
        solutions = ik.solve(_target(ik, arm), arm, q7=ik.q7_grid)
        assert not np.any(np.isclose(solutions[:, 6], arm[6], atol=1e-12, rtol=0.0))  # only the grid's
        close = np.abs(solutions[:, 6] - arm[6]) <= step + 1e-12  # the samples either side
        near += bool(np.any(close) and np.min(np.max(np.abs(solutions[close] - arm), axis=1)) < 0.25)
    # a pose at the edge of its joint-7 window (the arm near full stretch: the other joints move
    # fast with joint 7 there) may be missed by the nearer sample, or by both if the window is
    # narrower than a step
    assert near >= 0.95 * len(arms)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_target_beyond_reach_has_no_solution(world_factory, robot):
    ik = world_factory("tin_upright", robot).planner._ik
    reference = np.clip(np.zeros(len(ik.chain.lower)), ik.chain.lower, ik.chain.upper)
    for position in ([0.0, 0.75, 0.9], [1.5, 0.0, 0.3], [0.0, 0.0, 1.6]):
        assert len(ik.solve(make_transform(look_down_rotation(), position), reference)) == 0


@pytest.mark.parametrize("robot", ["ur5e", "ur5"])
def test_a_ur_joint_takes_its_representation_nearest_the_reference(world_factory, robot):
    ik = world_factory("tin_upright", robot).planner._ik
    arm = np.array([0.3, -1.2, 1.0, -0.8, -1.5, 0.4])
    T = _target(ik, arm)
    shifted = arm + np.array([-2 * np.pi, 0.0, 0.0, 2 * np.pi, 0.0, -2 * np.pi])  # all within +-2 pi
    assert np.all(shifted <= ik.chain.upper) and np.all(shifted >= ik.chain.lower)
    assert np.min(np.max(np.abs(ik.solve(T, shifted) - shifted), axis=1)) < 1e-9
    assert np.min(np.max(np.abs(ik.solve(T, arm) - arm), axis=1)) < 1e-9


def test_an_arm_of_another_shape_is_refused_by_name(world_factory):
    planner = world_factory("tin_upright", "panda").planner
    model, home, ids, site = planner.model, planner.home_q, planner.built.qpos_ids, planner._site
    with pytest.raises(ApvlmError, match="the panda arm's camera does not move as a chain of its hinges"):
        arm_ik(model, home, ids[::-1], site, "panda")  # tip to base: not the chain MuJoCo moves
    with pytest.raises(ApvlmError, match="the panda arm is not of the UR shape"):
        arm_ik(model, home, ids[:6], site, "panda")  # joint 7 held: a chain of six, of no known shape
    ur = world_factory("tin_upright", "ur5e").planner._ik.chain
    with pytest.raises(ApvlmError, match="the ur5e arm is not of the Franka shape"):
        FrankaIK(ur)


def test_the_accuracy_is_far_below_the_old_tolerances():
    assert ACCURACY <= 1e-6  # a solution is exact, not within the half millimetre IK used to accept
