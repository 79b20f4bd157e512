import threading
import time

import numpy as np
import pytest
from kinematic_arm import KinematicArm, RenderedCamera, wait_until

from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.core.scene import load_scene
from apvlm.world import WorldCheckError, check_world
from apvlm.world.protocol import WorkspaceBounds, WorldHalted
from apvlm.world.real.frames import ControllerFrames
from apvlm.world.real.safety import Safety
from apvlm.world.real.world import RealWorld
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scene():
    return load_scene("mug_inclined")


def real_world(
    scene,
    *,
    hardware_camera=CameraConfig(),
    safety=Safety(),
    confirm=None,
    seconds_per_waypoint=0.0,
    command_delay_s=0.0,
):
    """A RealWorld whose 'hardware' is a second simulated arm (camera mounted by hardware_camera)."""
    hardware = SimWorld(scene, "panda", camera=hardware_camera)
    twin = SimWorld(scene, "panda", bounds=safety.workspace)
    arm = KinematicArm(hardware, seconds_per_waypoint=seconds_per_waypoint, command_delay_s=command_delay_s)
    return RealWorld(
        arm,
        RenderedCamera(hardware),
        twin,
        frames=ControllerFrames(),
        T_flange_cam=twin.T_flange_cam,
        safety=safety,
        confirm=confirm,
    )


@pytest.fixture(scope="module")
def world(scene):
    w = real_world(scene)
    yield w
    w.close()
    w.arm.hardware.close()


def test_a_real_world_passes_the_world_check(world):
    check_world(world)
    assert world.arm.followed, "the check's motions went to the arm"


def test_a_calibration_error_shows_in_the_marker_check(scene):
    off = CameraConfig(mount_pos=(0.075, 0.0, 0.03))  # the camera is 1.5 cm from where the hand-eye file says
    w = real_world(scene, hardware_camera=off)
    try:
        with pytest.raises(WorldCheckError, match="'frames' failed"):
            check_world(w)
    finally:
        w.close()
        w.arm.hardware.close()


def test_the_camera_pose_comes_from_the_arm_not_the_twin(world):
    world.go_home()
    world.arm.hardware.set_arm_joints(world.arm.hardware.arm_joints + 0.01)  # someone nudged the arm
    obs = world.observe()
    assert np.allclose(obs.T_base_cam, world.arm.hardware.T_base_flange @ world.T_flange_cam)
    assert np.allclose(world.twin.arm_joints, world.arm.hardware.arm_joints), "the twin follows the arm"
    world.go_home()


def _targets() -> dict[str, np.ndarray]:
    down = look_down_rotation()
    return {
        "reachable": make_transform(down, [0.0, 0.35, 0.55]),
        "outside": make_transform(down, [0.0, 0.3, 1.4]),
        "unreachable": make_transform(down, [0.7, 0.9, 0.9]),
        "into the table": make_transform(down, [0.0, 0.3, 0.04]),
        "into the mug": make_transform(down, [0.0, 0.45, 0.06]),
    }


def test_sim_and_real_refuse_the_same_targets_with_the_same_reasons(world, scene):
    sim = SimWorld(scene, "panda")
    try:
        world.go_home()
        for name, T in _targets().items():
            expected = sim.check_camera(T)
            assert world.check_camera(T) == expected, name
            followed = len(world.arm.followed)
            motion = world.move_camera(T)
            assert (motion.ok, motion.reason) == (expected.ok, expected.reason), name
            assert len(world.arm.followed) == followed + (1 if expected.ok else 0), "refused targets send nothing"
            sim.move_camera(T)
            world.go_home()
            sim.go_home()
        reasons = {n: sim.check_camera(T).reason for n, T in _targets().items()}
        assert reasons["reachable"] is None and reasons["outside"].startswith("outside workspace")
        assert reasons["unreachable"] == "unreachable" and "collision" in reasons["into the table"]
    finally:
        sim.close()


def test_the_arm_follows_a_few_waypoints_of_the_twins_checked_path(world):
    world.go_home()
    start = world.arm.hardware.arm_joints
    T = make_transform(look_down_rotation(rot_x_rad=np.deg2rad(35)), [0.1, 0.4, 0.5])
    motion = world.move_camera(T)
    assert motion.ok
    waypoints = world.arm.followed[-1]
    assert 2 <= len(waypoints) < 40
    assert np.allclose(waypoints[0], start), "the arm's path starts where the arm was"
    assert np.linalg.norm(world.T_base_cam[:3, 3] - T[:3, 3]) < 2e-3
    assert np.allclose(motion.camera_path[-1], world.T_base_cam[:3, 3])
    world.go_home()


def test_a_fault_while_moving_halts_the_world(scene):
    w = real_world(scene)
    try:
        w.arm.fault_at = 1
        with pytest.raises(WorldHalted, match="reflex"):
            w.move_camera(_targets()["reachable"])
        assert w.check_camera(w.T_base_home).reason.startswith("halted: ")
        with pytest.raises(WorldHalted):
            w.go_home()
        assert len(w.arm.followed) == 1, "nothing is sent after a fault"
    finally:
        w.close()
        w.arm.hardware.close()


@pytest.mark.parametrize("command_delay_s", [0.0, 0.3], ids=["moving", "before the motion starts"])
def test_ctrl_c_while_moving_stops_the_arm_at_once(scene, command_delay_s, press_ctrl_c):
    w = real_world(scene, seconds_per_waypoint=0.5, command_delay_s=command_delay_s)
    try:
        target = _targets()["reachable"]

        def press_ctrl_c_once_following():
            wait_until(lambda: w.arm.followed, timeout=60)
            press_ctrl_c()

        presser = threading.Thread(target=press_ctrl_c_once_following)
        presser.start()
        with pytest.raises(WorldHalted, match="Ctrl-C"):
            w.move_camera(target)
        presser.join()
        assert w.arm.stops >= 1 and not w.arm.moving, "the world waited for the motion to end"
        q_stopped = w.arm.hardware.arm_joints
        time.sleep(0.6)
        assert np.array_equal(w.arm.hardware.arm_joints, q_stopped), "nothing moves after the halt"
        assert np.linalg.norm(w.arm.hardware.T_base_cam[:3, 3] - target[:3, 3]) > 0.05, "stopped on the way"
        with pytest.raises(WorldHalted, match="Ctrl-C"):
            w.go_home()
    finally:
        w.close()
        w.arm.hardware.close()


def test_a_dry_run_plans_and_moves_the_twin_but_never_the_arm(scene):
    w = real_world(scene, safety=Safety(dry_run=True))
    try:
        before = w.arm.hardware.arm_joints
        T = _targets()["reachable"]
        assert w.move_camera(T).ok
        assert w.arm.followed == []
        assert np.array_equal(w.arm.hardware.arm_joints, before)
        assert np.linalg.norm(w.T_base_cam[:3, 3] - T[:3, 3]) < 2e-3, "the pose follows the dry run"
        assert w.move_camera(_targets()["outside"]).reason.startswith("outside workspace")
    finally:
        w.close()
        w.arm.hardware.close()


def test_confirm_sees_the_plan_and_can_skip_or_stop(scene):
    answers = ["skip", "move", "stop"]
    previews = []

    def confirm(preview):
        previews.append(preview)
        return answers.pop(0)

    w = real_world(scene, confirm=confirm)
    try:
        w.observe()
        T = _targets()["reachable"]
        skipped = w.move_camera(T)
        assert (skipped.ok, skipped.reason, w.arm.followed) == (False, "skipped by the operator", [])
        assert w.move_camera(T).ok and len(w.arm.followed) == 1
        with pytest.raises(WorldHalted, match="operator"):
            w.go_home()
        assert len(w.arm.followed) == 1
        first = previews[0]
        assert np.allclose(first.T_base_target, T) and first.observation is not None
        assert first.length > 0 and first.camera_path.shape[1] == 3 and first.waypoints.shape[1] == 7
    finally:
        w.close()
        w.arm.hardware.close()


def test_the_workspace_box_is_the_bounds(scene):
    box = WorkspaceBounds(lo=(-0.5, 0.0, 0.3), hi=(0.5, 0.8, 0.9))
    w = real_world(scene, safety=Safety(workspace=box))
    try:
        assert w.bounds == box
        low = make_transform(look_down_rotation(), [0.0, 0.35, 0.25])
        assert w.check_camera(low).reason.startswith("outside workspace")
    finally:
        w.close()
        w.arm.hardware.close()


def test_a_fault_ends_the_episode_as_halted_and_the_record_says_why(scene, tmp_path, monkeypatch, capsys):
    import apvlm.app.run
    from apvlm.cli.main import main
    from apvlm.records.episode import read_episode

    w = real_world(scene)
    w.arm.fault_at, w.arm.fault_from_call = 1, 1  # not on the way home: in the episode's first move
    monkeypatch.setattr(apvlm.app.run, "make_real_world", lambda *args, **kwargs: w)
    out = tmp_path / "halted"
    argv = ["run", "--scene", "mug_inclined", "--robot", "panda", "--vlm", "oracle", "--out", str(out)]
    try:
        assert main(argv + ["--arm", "franky:192.0.2.1"]) == 3
    finally:
        w.arm.hardware.close()
    printed = capsys.readouterr()
    assert "the arm halted: halted: the kinematic arm stopped while moving: reflex" in printed.err
    record = read_episode(out)
    assert record.termination == "halted" and not record.success
    assert record.steps[-1].outcome == "halted"
    assert any("reflex" in a for a in record.steps[-1].attempts)
    assert record.hardware is not None and record.hardware.versions == {"driver": "kinematic test double"}
    assert (out / "episode.html").is_file()


def test_a_fault_on_the_way_home_is_said_in_one_line_with_the_halt_code(scene, tmp_path, monkeypatch, capsys):
    import apvlm.app.run
    from apvlm.cli.main import main

    w = real_world(scene)
    w.arm.fault_at = 1
    monkeypatch.setattr(apvlm.app.run, "make_real_world", lambda *args, **kwargs: w)
    argv = [
        "run",
        "--scene",
        "mug_inclined",
        "--vlm",
        "oracle",
        "--out",
        str(tmp_path / "h"),
        "--arm",
        "franky:192.0.2.1",
    ]
    try:
        assert main(argv) == 3
    finally:
        w.arm.hardware.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("apvlm: the arm halted before the episode began: ")
