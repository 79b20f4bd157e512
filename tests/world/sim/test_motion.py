"""The motion planner: a refusal always says why, and its short cuts give the exhaustive answers."""

import daqp
import mink
import mujoco
import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import look_down_rotation, make_transform, matrix_to_quat
from apvlm.world.sim import motion
from apvlm.world.sim.motion import IKResult, MotionPlanner


@pytest.fixture(autouse=True)
def _no_solves_kept():
    """Every test solves afresh (the counts of QP solves would otherwise depend on the order)."""
    motion._SOLVES.clear()
    yield
    motion._SOLVES.clear()


def test_an_ik_result_has_a_reason_exactly_when_it_failed():
    q = np.zeros(9)
    assert IKResult(True, q, 0.0, 0.0).reason is None
    assert IKResult(False, q, 0.1, 0.0, "unreachable").reason == "unreachable"
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(False, q, 0.1, 0.0)  # plan() would have crashed on reason.replace
    with pytest.raises(ApvlmError, match="reason exactly when it failed"):
        IKResult(True, q, 0.0, 0.0, "collision: table")


@pytest.fixture
def qp_solves(monkeypatch):
    """Counts the QP solves (one per IK step)."""
    count = [0]
    solve = daqp.solve

    def counting(*args, **kwargs):
        count[0] += 1
        return solve(*args, **kwargs)

    monkeypatch.setattr(daqp, "solve", counting)
    return count


@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_an_ik_step_gives_minks_velocity_to_the_bit(world_factory, robot):
    planner = world_factory("tin_upright", robot).planner
    rng = np.random.default_rng(11)
    for T in _near_the_base(100, seed=12):
        q, target = planner.home_q.copy(), planner.home_q.copy()
        arm = rng.uniform(planner._joint_lo, planner._joint_hi)
        at = rng.integers(3, size=len(arm))  # some joints at a limit: the QP's constraints bind
        q[planner.built.qpos_ids] = np.where(at == 0, planner._joint_lo, np.where(at == 1, planner._joint_hi, arm))
        target[planner.built.qpos_ids] = rng.uniform(planner._joint_lo, planner._joint_hi)
        _set_ik(planner, q, T, posture=target)
        assert np.array_equal(planner._velocity(0.2), _minks_velocity(planner))


def _set_ik(planner: MotionPlanner, q: np.ndarray, T: np.ndarray, *, posture: np.ndarray) -> None:
    """Put the planner's IK at ``q``, aiming the camera at ``T`` with ``posture`` as the posture target."""
    planner._configuration.update(q.copy())
    planner._task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(matrix_to_quat(T[:3, :3])), T[:3, 3]))
    planner._posture.set_target(posture)


def _minks_velocity(planner: MotionPlanner) -> np.ndarray:
    """The IK step's velocity as ``mink.solve_ik`` computes it, with the planner's settings."""
    return mink.solve_ik(
        planner._configuration, [planner._task, planner._posture], 0.2, "daqp", damping=1e-4, limits=[planner._limit]
    )


def _near_the_base(n: int, seed: int) -> list[np.ndarray]:
    """``n`` camera poses around the arm's base, some of them out of reach: positions within 0.3 m
    of the base axis and up to 0.6 m high, orientations looking down with up to 0.6 rad of tilt."""
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(n):
        tilt_x, tilt_y = rng.uniform(-0.6, 0.6, size=2)
        position = [*rng.uniform(-0.3, 0.3, size=2), rng.uniform(0.05, 0.6)]
        poses.append(make_transform(look_down_rotation(rot_x_rad=tilt_x, rot_y_rad=tilt_y), position))
    return poses


def _exhaustive(planner: MotionPlanner, monkeypatch) -> None:
    """The planner with no unavoidable collision: every restart is solved, as before the short cut."""
    monkeypatch.setattr(planner, "_unavoidable_depth", np.inf)


def _targets(world) -> dict[str, np.ndarray]:
    tin = world.placement.by_name("tin").T_base_obj[:3, 3]
    return {
        "hand in the table": make_transform(look_down_rotation(), [0.0, 0.45, 0.02]),
        "fingers just touching the table": make_transform(look_down_rotation(), [0.0, 0.45, 0.08]),
        "camera in the tin": make_transform(look_down_rotation(), tin + [0.0, 0.0, 0.08]),
        "above the tin": make_transform(look_down_rotation(rot_x_rad=0.3), tin + [0.0, -0.1, 0.3]),
        "beyond reach": make_transform(look_down_rotation(), [0.0, 0.75, 0.9]),
    }


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_solve_gives_the_exhaustive_answer_and_leaves_the_random_stream_where_it_would(
    world_factory, robot, monkeypatch
):
    world = world_factory("tin_upright", robot)
    planner = world.planner
    for name, T in _targets(world).items():
        fast_rng, slow_rng = np.random.default_rng(7), np.random.default_rng(7)
        fast = planner.solve(T, q_start=world.q, rng=fast_rng)
        with monkeypatch.context() as m:
            _exhaustive(planner, m)
            slow = planner.solve(T, q_start=world.q, rng=slow_rng)
        assert fast.reason == slow.reason, name
        assert np.array_equal(fast.q, slow.q), name
        assert (fast.position_error, fast.orientation_error) == (slow.position_error, slow.orientation_error)
        assert fast_rng.bit_generator.state == slow_rng.bit_generator.state, name  # later plans see the same seeds


def test_the_ur5e_wrist_point_never_comes_nearer_to_the_base_axis_than_the_shoulder_offset(world_factory):
    planner = world_factory("tin_upright", "ur5e").planner
    assert planner._cylinder is not None
    shoulder, axis, offset, wrist_in_cam, _ = planner._cylinder
    assert offset == pytest.approx(0.134)  # 0.138 - 0.131 + 0.127 m along the parallel axes (Menagerie)
    rng = np.random.default_rng(0)
    for _ in range(500):
        q = planner.home_q.copy()
        q[planner.built.qpos_ids] = rng.uniform(planner._joint_lo, planner._joint_hi)
        T = planner.camera_pose(q)
        wrist = T[:3, :3] @ wrist_in_cam + T[:3, 3] - shoulder
        assert np.linalg.norm(wrist - np.dot(wrist, axis) * axis) >= offset - 1e-9
        assert not planner._out_of_reach(T)  # a pose the arm takes is never proved out of reach


def test_the_panda_has_no_shoulder_cylinder(world_factory):
    assert world_factory("tin_upright", "panda").planner._cylinder is None  # its axes 2-5 are not parallel


@pytest.mark.slow
def test_a_target_proved_out_of_reach_is_refused_without_a_qp_solve_as_the_search_would_refuse_it(
    world_factory, qp_solves, monkeypatch
):
    world = world_factory("tin_upright", "ur5e")
    planner = world.planner
    proved = 0
    for T in _near_the_base(40, seed=5):
        if not planner._out_of_reach(T):
            continue
        proved += 1
        fast_rng, slow_rng = np.random.default_rng(7), np.random.default_rng(7)
        before = qp_solves[0]
        fast = planner.solve(T, q_start=world.q, rng=fast_rng)
        assert qp_solves[0] == before
        with monkeypatch.context() as m:
            m.setattr(planner, "_cylinder", None)  # the search alone
            slow = planner.solve(T, q_start=world.q, rng=slow_rng)
        assert fast.reason == slow.reason == "unreachable"
        assert fast_rng.bit_generator.state == slow_rng.bit_generator.state  # later plans see the same seeds
        assert np.array_equal(fast.q, world.q)
        if proved == 8:
            break
    assert proved == 8


@pytest.mark.slow
def test_a_solve_kept_from_another_world_of_the_arm_is_the_solve_made_afresh(world_factory, qp_solves):
    first, other = world_factory("tin_upright", "panda", 0).planner, world_factory("tin_upright", "panda", 1).planner
    assert first._kinematics == other._kinematics  # the objects moved, the arm did not
    assert world_factory("tin_upright", "ur5e").planner._kinematics != first._kinematics
    T = _targets(world_factory("tin_upright", "panda", 0))["above the tin"]
    fresh = first._solve_from(first.home_q, T)
    solves = qp_solves[0]
    kept = other._solve_from(other.home_q, T)
    assert qp_solves[0] == solves and np.array_equal(kept, fresh)
    kept[0] += 1.0  # the caller's copy
    assert np.array_equal(other._solve_from(other.home_q, T), fresh)
    motion._SOLVES.clear()
    assert np.array_equal(other._solve_from(other.home_q, T), fresh) and qp_solves[0] > solves


@pytest.mark.slow
def test_a_camera_pose_that_sinks_the_hand_into_the_table_is_refused_at_the_first_seed_reaching_it(
    world_factory, qp_solves, monkeypatch
):
    world = world_factory("tin_upright", "panda")
    T = _targets(world)["hand in the table"]
    ik = world.planner.solve(T, q_start=world.q, rng=np.random.default_rng(7))
    assert not ik.ok and "table|hand" in ik.reason
    fast = qp_solves[0]
    assert fast <= world.planner.max_iterations  # one seed: no other seed can move the hand
    with monkeypatch.context() as m:
        _exhaustive(world.planner, m)
        world.planner.solve(T, q_start=world.q, rng=np.random.default_rng(7))
    assert qp_solves[0] - fast > 5 * world.planner.max_iterations  # the 26 restarts it spared


def test_the_geoms_fixed_by_the_camera_pose_are_the_hand_its_fingers_and_the_camera(world_factory):
    planner = world_factory("tin_upright", "panda").planner
    model = planner.model
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.geom_bodyid[planner._camera_geom]}
    assert bodies == {"link7", "hand", "left_finger", "right_finger"}  # link7 is welded to the hand
    assert 0.002 < planner._unavoidable_depth < 0.005  # the tolerances' reach over the fingers' length


def _steps_without_cycles(planner: MotionPlanner, seed: np.ndarray, T: np.ndarray) -> np.ndarray:
    """What ``_solve_from`` computed before it looked for cycles: every step up to the limit."""
    _set_ik(planner, seed, T, posture=seed)
    for _ in range(planner.max_iterations):
        planner._configuration.integrate_inplace(_minks_velocity(planner), 0.2)
        if planner._converged(T):
            break
    return planner._apply_fixed(planner._configuration.q.copy())


@pytest.mark.slow
def test_ik_stuck_in_a_cycle_stops_early_at_the_configuration_all_its_steps_would_reach(world_factory, qp_solves):
    world = world_factory("tin_upright", "ur5e")
    planner = world.planner
    T = _targets(world)["beyond reach"]
    rng = np.random.default_rng(3)
    spared = 0
    for _ in range(6):
        seed = planner.home_q.copy()
        seed[planner.built.qpos_ids] = rng.uniform(planner._joint_lo, planner._joint_hi)
        before = qp_solves[0]
        q = planner._solve_from(seed, T)
        used = qp_solves[0] - before
        assert np.array_equal(q, _steps_without_cycles(planner, seed, T))
        spared += planner.max_iterations - used
    assert spared > 0  # some seeds did cycle (else this test shows nothing)


@pytest.mark.slow
def test_contacts_name_each_penetrating_pair_of_the_arm_once(world_factory):
    world = world_factory("tin_upright", "panda")
    planner = world.planner
    T = _targets(world)["camera in the tin"]
    ik = planner.solve(T, q_start=world.q)
    hits = planner.contacts(ik.q)
    assert len(hits) == len(set(hits)) and "camera_housing|tin" in hits
    assert all(pair.count("|") == 1 for pair in hits)
    assert planner.contacts(world.q) == []  # home is free


@pytest.mark.slow
def test_a_check_settles_for_the_free_joint_line_and_spares_the_cartesian_path(world_factory, qp_solves):
    world = world_factory("tin_upright", "panda")
    planner = world.planner
    T = _targets(world)["above the tin"]
    full = planner.plan(T, q_start=world.q, rng=np.random.default_rng(1))
    full_solves = qp_solves[0]
    check = planner.plan(T, q_start=world.q, rng=np.random.default_rng(1), shortest=False)
    assert full.ok and check.ok and check.reason is None
    assert qp_solves[0] - full_solves < full_solves  # the IK of the goal, not of the path
    assert np.array_equal(check.ik.q, full.ik.q) and np.allclose(check.q_path[-1], check.ik.q)
    assert not any(planner.contacts(q) for q in check.q_path)
