"""A whole episode on a real driver: franky against franky-sim (an FR3), with the twin camera."""

import threading
import time

import numpy as np
import pytest

from apvlm.app.run import RunOptions, run_one
from apvlm.app.worlds import HardwareOptions, make_real_world
from apvlm.cli.main import main
from apvlm.core.geometry import invert_transform
from apvlm.core.scene import load_scene
from apvlm.records.episode import read_episode
from apvlm.viewer import write_episode_page
from apvlm.world import check_world
from apvlm.world.protocol import WorldHalted
from apvlm.world.real.safety import Safety

pytestmark = pytest.mark.slow

FAST = Safety(speed=0.5)  # the simulator has no reflexes to trip; keep the suite's time down


def test_a_franky_world_passes_the_world_check(franky_sim):
    with make_real_world(
        load_scene("mug_inclined"), "fr3", HardwareOptions(arm=f"franky:{franky_sim}", safety=FAST, realtime="ignore")
    ) as world:
        check_world(world)


def test_an_oracle_episode_on_franky_sim_is_answered_and_recorded(franky_sim, tmp_path):
    from apvlm.world.real.franky_arm import FrankyArm

    out = tmp_path / "episode"
    options = RunOptions(
        scene="mug_inclined",
        robot="fr3",
        method="3Dx",
        vlm="oracle",
        out=out,
        hardware=HardwareOptions(arm=f"franky:{franky_sim}", camera="twin", safety=FAST, realtime="ignore"),
    )
    run = run_one(options)
    assert run.episode.termination == "answered" and run.episode.success, run.episode.steps[-1].attempts
    assert any(s.motion is not None for s in run.episode.steps), "the arm moved"

    record = read_episode(out)
    assert record.hardware is not None and record.hardware.arm == f"franky:{franky_sim}"
    assert record.hardware.versions["franky"]
    # the flange franky reports now, against the record's last camera pose and the hand-eye transform
    with make_real_world(load_scene("mug_inclined"), "fr3", options.hardware) as world:
        T_base_flange_recorded = record.steps[-1].camera.matrix() @ invert_transform(world.T_flange_cam)
        arm = world.arm
        assert isinstance(arm, FrankyArm)
        T_base_flange_now = world.frames.base_flange(arm.flange_pose())
    assert np.linalg.norm(T_base_flange_now[:3, 3] - T_base_flange_recorded[:3, 3]) < 0.01

    page = write_episode_page(out)
    assert f"arm franky:{franky_sim}, camera twin" in page.read_text()


def test_robot_check_against_franky_sim(franky_sim, capsys):
    assert (
        main(
            [
                "robot",
                "check",
                "--arm",
                f"franky:{franky_sim}",
                "--robot",
                "fr3",
                "--speed",
                "0.5",
                "--realtime",
                "ignore",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "franky" in out and "camera up 2 cm: arrived" in out and "camera back: arrived" in out


def test_a_dry_run_episode_never_moves_the_arm(franky_sim, tmp_path, capsys):
    from apvlm.world.real.franky_arm import FrankyArm

    arm = FrankyArm(franky_sim, realtime_config="ignore")
    before = arm.joint_positions()
    arm.close()
    argv = ["run", "--scene", "mug_inclined", "--robot", "fr3", "--vlm", "oracle", "--out", str(tmp_path / "dry")]
    argv += ["--arm", f"franky:{franky_sim}", "--realtime", "ignore", "--dry-run"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "motion 1: camera to" in out and (tmp_path / "dry.confirm.png").is_file()
    assert read_episode(tmp_path / "dry").hardware.dry_run
    arm = FrankyArm(franky_sim, realtime_config="ignore")
    try:
        # franky-sim's joints settle by up to ~2 mrad after the previous test's motion; an
        # episode's first move turns some joint by more than 0.1 rad.
        assert np.abs(arm.joint_positions() - before).max() < 1e-2, "the arm stayed where it was"
    finally:
        arm.close()


def test_ctrl_c_stops_franky_at_once(franky_sim, press_ctrl_c):
    slow = Safety(speed=0.05)
    options = HardwareOptions(arm=f"franky:{franky_sim}", safety=slow, realtime="ignore")
    with make_real_world(load_scene("mug_inclined"), "fr3", options) as world:
        world.go_home()
        target = world.T_base_home.copy()
        target[:3, 3] += [0.2, 0.0, -0.3]
        start = world.joint_positions

        def press_ctrl_c_once_moving():
            arm = world.arm
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and np.abs(arm.joint_positions() - start).max() < 0.02:
                time.sleep(0.01)
            press_ctrl_c()

        presser = threading.Thread(target=press_ctrl_c_once_moving)
        presser.start()
        began = time.monotonic()
        with pytest.raises(WorldHalted, match="Ctrl-C"):
            world.move_camera(target)
        presser.join()
        assert time.monotonic() - began < 15
        q_stop = world.arm.joint_positions()
        time.sleep(0.5)
        assert np.abs(world.arm.joint_positions() - q_stop).max() < 0.01, "the arm is at rest"
        assert np.linalg.norm(world.flange_pose()[:3, 3] - (target @ np.linalg.inv(world.T_flange_cam))[:3, 3]) > 0.05


def test_robot_check_names_the_wheel_a_panda_needs(franka_of_server_version, capsys):
    with franka_of_server_version(5) as host:
        assert main(["robot", "check", "--arm", f"franky:{host}", "--robot", "panda", "--realtime", "ignore"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "server version 5" in err
    assert "pip install" in err and "by-robot-server-version/5/" in err
