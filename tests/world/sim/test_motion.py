"""The motion planner: a refusal always says why; the solution is the free one nearest the start."""

import mujoco
import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.world.sim.motion import IKResult, MotionPlanner


def test_an_ik_result_has_a_reason_exactly_when_it_failed():
    q = np.zeros(9)
    assert IKResult(True, q, 0.0, 0.0).reason is None
    assert IKResult(False, q, 0.1, 0.0, "unreachable").reason == "unreachable"
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(False, q, 0.1, 0.0)  # plan() would have crashed on reason.replace
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(True, q, 0.0, 0.0, "collision: table")


def _targets(world) -> dict[str, np.ndarray]:
    tin = world.placement.by_name("tin").T_base_obj[:3, 3]
    return {
        "camera in the tin": make_transform(look_down_rotation(), tin + [0.0, 0.0, 0.08]),
        "above the tin": make_transform(look_down_rotation(rot_x_rad=0.3), tin + [0.0, -0.1, 0.3]),
        "beyond reach": make_transform(look_down_rotation(), [0.0, 0.75, 0.9]),
    }


@pytest.fixture
def contact_checks(monkeypatch):
    """Counts the planner's contact checks (each an mj_kinematics and mj_collision)."""
    count = [0]
    checks = MotionPlanner._contacts

    def counting(self, q):
        count[0] += 1
        return checks(self, q)

    monkeypatch.setattr(MotionPlanner, "_contacts", counting)
    return count


@pytest.mark.parametrize("robot", ["panda", "fr3", "ur5e", "ur5"])
def test_the_solution_is_the_free_one_nearest_the_start(world_factory, robot):
    world = world_factory("tin_upright", robot)
    planner = world.planner
    T = _targets(world)["above the tin"]
    ik = planner.solve(T, q_start=world.q)
    assert ik.ok and ik.position_error < 1e-9 and ik.orientation_error < 1e-9
    start = world.q[planner.built.qpos_ids]
    solutions = planner._ik.solve(T, start)
    free = [s for s in solutions if not planner.contacts(planner._configuration(world.q, s))]
    nearest = min(free, key=lambda s: float(np.linalg.norm(s - start)))
    assert np.array_equal(ik.q[planner.built.qpos_ids], nearest)
    assert np.allclose(planner.camera_pose(ik.q), T, atol=1e-9, rtol=0.0)


@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_a_target_beyond_reach_is_refused_as_unreachable_with_no_contact_check(world_factory, robot, contact_checks):
    world = world_factory("tin_upright", robot)
    ik = world.planner.solve(_targets(world)["beyond reach"], q_start=world.q)
    assert (ik.ok, ik.reason, contact_checks[0]) == (False, "unreachable", 0)
    assert np.array_equal(ik.q, world.q)
    plan = world.planner.plan(_targets(world)["beyond reach"], q_start=world.q)
    assert (plan.ok, plan.reason, len(plan.q_path)) == (False, "unreachable", 0)


@pytest.mark.parametrize(("robot", "height"), [("panda", 0.02), ("ur5e", -0.01)])
def test_a_camera_pose_that_sinks_the_hand_into_the_table_is_refused_at_the_first_check(
    world_factory, robot, height, contact_checks
):
    world = world_factory("tin_upright", robot)
    T = make_transform(look_down_rotation(), [0.0, 0.45, height])  # the Franka's fingers, the UR's camera
    assert len(world.planner._ik.solve(T, world.q[world.built.qpos_ids])) > 1  # reached, many ways
    ik = world.planner.solve(T, q_start=world.q)
    assert not ik.ok and ik.reason.startswith("collision: ") and "table|" in ik.reason
    assert contact_checks[0] == 1  # the camera is sunk: no other solution can free it
    plan = world.planner.plan(T, q_start=world.q)
    assert not plan.ok and plan.reason == ik.reason.replace("collision", "collision at goal")


def test_colliding_solutions_are_checked_a_bounded_number_of_times(world_factory, contact_checks, monkeypatch):
    world = world_factory("tin_upright", "panda")
    planner = world.planner
    T = _targets(world)["above the tin"]
    monkeypatch.setattr(
        planner,
        "_contacts",
        lambda q: (contact_checks.__setitem__(0, contact_checks[0] + 1), (["link3|tin"], False))[1],
    )
    ik = planner.solve(T, q_start=world.q)
    assert (ik.ok, ik.reason) == (False, "collision: link3|tin")
    solutions = planner._ik.solve(T, world.q[world.built.qpos_ids])
    assert len(solutions) > planner.max_checks and contact_checks[0] == planner.max_checks
    start = world.q[world.built.qpos_ids]
    nearest = solutions[np.argmin(np.linalg.norm(solutions - start, axis=1))]
    assert np.array_equal(ik.q[world.built.qpos_ids], nearest)  # the nearest colliding one


def test_a_path_blocked_every_way_is_refused_as_a_collision_on_the_path(world_factory, monkeypatch):
    world = world_factory("tin_upright", "ur5e")
    planner = world.planner
    monkeypatch.setattr(planner, "_first_collision", lambda path: ["forearm_link|tin"])
    plan = planner.plan(_targets(world)["above the tin"], q_start=world.q)
    assert (plan.ok, plan.reason, len(plan.q_path)) == (False, "collision on path: forearm_link|tin", 0)
    assert plan.ik.ok


@pytest.mark.slow
def test_contacts_name_each_penetrating_pair_of_the_arm_once(world_factory):
    world = world_factory("tin_upright", "panda")
    planner = world.planner
    ik = planner.solve(_targets(world)["camera in the tin"], q_start=world.q)
    hits = planner.contacts(ik.q)
    assert len(hits) == len(set(hits)) and "camera_housing|tin" in hits
    assert all(pair.count("|") == 1 for pair in hits)
    assert planner.contacts(world.q) == []  # home is free


@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_the_cartesian_path_follows_the_camera_line_in_small_joint_steps(world_factory, robot):
    world = world_factory("tin_upright", robot)
    planner = world.planner
    T = _targets(world)["above the tin"]
    path = planner._cartesian_path(world.q, T)
    assert path is not None
    assert np.allclose(planner.camera_pose(path[-1]), T, atol=1e-9, rtol=0.0)
    assert np.max(np.abs(np.diff(path, axis=0))) <= planner.path_step + 1e-12
    start, goal = planner.camera_pose(world.q)[:3, 3], T[:3, 3]
    direction = (goal - start) / np.linalg.norm(goal - start)
    for q in path:
        offset = planner.camera_pose(q)[:3, 3] - start
        assert np.linalg.norm(offset - np.dot(offset, direction) * direction) < 0.005  # near the line
    assert not any(planner.contacts(q) for q in path)


def test_a_check_settles_for_the_free_joint_line_and_spares_the_cartesian_path(world_factory, monkeypatch):
    world = world_factory("tin_upright", "panda")
    planner = world.planner
    T = _targets(world)["above the tin"]
    full = planner.plan(T, q_start=world.q)
    tracked = []
    track = planner._cartesian_path
    monkeypatch.setattr(planner, "_cartesian_path", lambda q, T: tracked.append(1) or track(q, T))
    check = planner.plan(T, q_start=world.q, shortest=False)
    assert full.ok and check.ok and check.reason is None and not tracked
    assert np.array_equal(check.ik.q, full.ik.q) and np.array_equal(check.q_path[-1], check.ik.q)
    assert not any(planner.contacts(q) for q in check.q_path)


def test_the_geoms_fixed_by_the_camera_pose_are_the_hand_its_fingers_and_the_camera(world_factory):
    planner = world_factory("tin_upright", "panda").planner
    model = planner.model
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.geom_bodyid[planner._camera_geom]}
    assert bodies == {"link7", "hand", "left_finger", "right_finger"}  # link7 is welded to the hand
    assert 0.001 < planner._unavoidable_depth < 0.0011  # the detector's millimetre and the IK's rounding
