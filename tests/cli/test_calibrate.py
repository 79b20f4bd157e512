"""``apvlm calibrate``: the parser, intrinsics from a folder and a video, hand-eye on the simulator, the board."""

from __future__ import annotations

import argparse
import dataclasses
import io
import re

import cv2
import numpy as np
import pytest

from apvlm.app.calibrate import calibrate_handeye, calibrate_intrinsics_from, default_handeye_poses, read_images
from apvlm.cli.calibrate import add_calibrate_arguments, handeye_command, teach_command
from apvlm.core.errors import ConfigError
from apvlm.core.scene import load_scene
from apvlm.perception.charuco import CharucoSpec
from apvlm.perception.errors import CalibrationError
from apvlm.world.real.handeye import HandEyeError, load_handeye, load_poses, write_poses
from apvlm.world.sim.robots import CameraConfig
from apvlm.world.sim.world import SimWorld
from perception.charuco_views import TRUE, board_views


class Borrowed:
    """The module's simulated world lent to a command that closes what it is given: close() only notes it."""

    def __init__(self, world, on_close=lambda: None):
        self._world, self._on_close = world, on_close

    def __getattr__(self, name):
        return getattr(self._world, name)

    def close(self):
        self._on_close()


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="apvlm")
    add_calibrate_arguments(parser.add_subparsers(dest="command", required=True).add_parser("calibrate"))
    return parser.parse_args(argv)


@pytest.fixture(scope="module")
def pictures(tmp_path_factory):
    """A folder of ten rendered board pictures (~3 s)."""
    folder = tmp_path_factory.mktemp("charuco")
    images, _ = board_views(10)
    for k, image in enumerate(images):
        cv2.imwrite(str(folder / f"view_{k:02d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    (folder / "notes.txt").write_text("not an image")
    return folder, images


@pytest.mark.slow
def test_calibrate_intrinsics_writes_a_file_the_overlay_reads(pictures, tmp_path):
    folder, _ = pictures
    out_file = tmp_path / "intrinsics.toml"
    args = parse(["calibrate", "intrinsics", str(folder), "--out", str(out_file), "--dist", "0"])
    out = io.StringIO()
    assert args.func(args, out=out) == 0
    text = out.getvalue()
    assert "10 of 10 images used" in text and f"intrinsics: {out_file}" in text
    from apvlm.perception.intrinsics_file import load_intrinsics, load_intrinsics_file

    intrinsics = load_intrinsics(out_file)
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(intrinsics, name) == pytest.approx(getattr(TRUE, name), rel=0.01)
    assert load_intrinsics_file(out_file).rms_px < 0.5


@pytest.mark.slow
def test_intrinsics_from_a_video(pictures, tmp_path):
    _, images = pictures
    video = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5, (640, 480))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    for image in images:
        for _ in range(3):
            writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    writer.release()
    assert len(list(read_images(video, max_frames=10))) == 10
    result = calibrate_intrinsics_from(video, CharucoSpec(), dist_coeffs=0, max_frames=10)
    assert result.n_images == 10 and result.calibration.n_used >= 8
    assert result.intrinsics.fx == pytest.approx(TRUE.fx, rel=0.01)


def test_intrinsics_are_written_only_as_toml_checked_before_calibrating(tmp_path):
    args = parse(["calibrate", "intrinsics", str(tmp_path / "no_such_folder"), "--out", str(tmp_path / "k.json")])
    with pytest.raises(ConfigError, match=r"k\.json: intrinsics files are TOML: name the file \.toml"):
        args.func(args, out=io.StringIO())


def test_unreadable_sources_are_named(tmp_path):
    with pytest.raises(CalibrationError, match="no images"):
        list(read_images(tmp_path))
    with pytest.raises(CalibrationError, match="no such folder or video"):
        list(read_images(tmp_path / "missing"))
    (tmp_path / "one.png").write_bytes(b"")
    with pytest.raises(CalibrationError, match="not one picture"):
        list(read_images(tmp_path / "one.png"))
    with pytest.raises(CalibrationError, match="cannot read the image"):
        list(read_images(tmp_path))
    (tmp_path / "one.png").unlink()
    _, jpeg = cv2.imencode(".jpg", np.full((64, 64, 3), 200, np.uint8))
    (tmp_path / "cut.jpg").write_bytes(jpeg.tobytes()[: len(jpeg) // 2])  # a copy that stopped half-way
    with pytest.raises(CalibrationError, match="cut.jpg: the JPEG is truncated"):
        list(read_images(tmp_path))


def test_the_board_is_written_to_print(tmp_path):
    out_file = tmp_path / "board.png"
    args = parse(["calibrate", "board", "--out", str(out_file), "--dpi", "254", "--squares", "5x4"])
    out = io.StringIO()
    assert args.func(args, out=out) == 0
    image = cv2.imread(str(out_file), cv2.IMREAD_GRAYSCALE)
    assert image.shape == (1600 + 200, 2000 + 200)  # 10 px per mm, 10 mm margins
    assert "200 x 160 mm" in out.getvalue()
    with pytest.raises(ConfigError, match="--squares must be COLSxROWS"):
        bad = parse(["calibrate", "board", "--out", str(out_file), "--squares", "seven"])
        bad.func(bad)


@pytest.fixture(scope="module")
def sim_world():
    world = SimWorld(
        load_scene("golfball_mug"),
        "panda",
        camera=CameraConfig(mount_pos=(0.05, -0.02, 0.045), mount_euler_deg=(6.0, -4.0, 84.0)),
    )
    yield world
    world.close()


@pytest.mark.slow
def test_calibrate_handeye_on_the_simulator_writes_the_mount(sim_world, tmp_path):
    out_file = tmp_path / "handeye.toml"
    args = parse(
        ["calibrate", "handeye", "--arm", "franky:10.0.0.2", "--robot", "panda", "--scene", "golfball_mug",
         "--n-poses", "10", "--settle", "0", "--out", str(out_file)]
    )  # fmt: skip
    out = io.StringIO()
    closed = []

    def make_world(parsed):
        assert parsed is args
        return Borrowed(sim_world, on_close=lambda: closed.append(True))

    assert handeye_command(args, make_world=make_world, out=out) == 0
    assert closed == [True]
    text = out.getvalue()
    assert "pose 10/10" in text and "chosen: " in text and f"hand-eye: {out_file}" in text
    for method in ("tsai", "park", "horaud", "andreff", "daniilidis"):
        assert method in text
    handeye = load_handeye(out_file)
    assert (handeye.robot, handeye.driver, handeye.camera) == ("panda", "franky", "realsense")
    assert handeye.n_poses is not None and handeye.n_poses >= 8
    truth = sim_world.T_flange_cam
    assert 1000.0 * np.linalg.norm(handeye.T_flange_cam[:3, 3] - truth[:3, 3]) < 2.0
    assert handeye.consistency_mm is not None and handeye.consistency_mm < 1.0


@pytest.mark.slow
def test_too_few_usable_poses_is_an_error_listing_why(sim_world, tmp_path):
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.4, 3.0]
    with pytest.raises(HandEyeError, match=r"only 0 of 3 poses saw the board \(need 8\): pose 0: refused: outside"):
        calibrate_handeye(sim_world, [far] * 3, tmp_path / "h.toml", settle_s=0.0)
    assert not (tmp_path / "h.toml").exists()


def test_handeye_takes_the_shared_hardware_options():
    args = parse(["calibrate", "handeye", "--arm", "ur:10.0.0.3", "--robot", "ur5e", "--scene", "golfball_mug",
                  "--out", "h.toml"])  # fmt: skip
    assert args.camera == "realsense"  # not the shared default, twin: that would calibrate the twin's own mount
    assert (args.handeye, args.markers, args.intrinsics, args.workspace) == (None, None, None, None)
    assert (args.speed, args.confirm, args.dry_run) == (0.1, False, False)
    with pytest.raises(SystemExit):  # --arm is required here
        parse(["calibrate", "handeye", "--robot", "ur5e", "--scene", "golfball_mug", "--out", "h.toml"])


def test_handeye_checks_its_options_before_building_a_world(tmp_path):
    base = ["calibrate", "handeye", "--arm", "franky:10.0.0.2", "--robot", "panda", "--scene", "golfball_mug",
            "--out", str(tmp_path / "h.toml")]  # fmt: skip

    def make_world(parsed):
        raise AssertionError("no world for bad options")

    cases = {
        ("--workspace", "1,2"): "--workspace must be six numbers",
        ("--handeye", str(tmp_path / "none.toml")): "--handeye file .* does not exist",
        ("--arm", "kuka:10.0.0.9"): "--arm must be DRIVER:HOST",
    }
    for extra, message in cases.items():
        with pytest.raises(ConfigError, match=message):
            handeye_command(parse([*base, *extra]), make_world=make_world, out=io.StringIO())


@pytest.mark.slow
def test_handeye_builds_the_real_world_of_the_options_and_a_dry_run_writes_nothing(sim_world, tmp_path, monkeypatch):
    import apvlm.app.worlds

    guess = tmp_path / "guess.toml"
    guess.write_text("")  # only its existence is checked before the world is built
    out_file = tmp_path / "handeye.toml"
    args = parse(
        ["calibrate", "handeye", "--arm", "franky:10.0.0.2", "--robot", "panda", "--scene", "golfball_mug",
         "--camera", "usb:0", "--handeye", str(guess), "--speed", "0.2", "--n-poses", "3", "--dry-run",
         "--out", str(out_file)]
    )  # fmt: skip
    built = []

    def make_real_world(scene, robot, options, *, confirm=None):
        built.append((scene.name, robot, options, confirm))
        return Borrowed(sim_world)

    monkeypatch.setattr(apvlm.app.worlds, "make_real_world", make_real_world)
    out = io.StringIO()
    assert handeye_command(args, out=out) == 0
    [(scene, robot, options, confirm)] = built
    assert (scene, robot) == ("golfball_mug", "panda")
    # usb:0 without a calibrated hand-eye is fine here (the file is the starting guess)
    assert (options.arm, options.camera, options.handeye) == ("franky:10.0.0.2", "usb:0", guess)
    assert options.safety.speed == 0.2 and options.safety.dry_run
    assert confirm is not None  # a dry run shows every motion
    text = out.getvalue()
    assert "pose 3/3: " in text and "dry run: 3 of 3 poses reachable; no hand-eye file written" in text
    assert not out_file.exists()


def test_robot_defaults_from_the_driver(tmp_path):
    handeye = parse(["calibrate", "handeye", "--arm", "ur:10.0.0.3", "--scene", "golfball_mug", "--out", "h.toml"])
    assert handeye.robot is None  # not required: the driver's twin model
    teach = parse(["calibrate", "teach", "--arm", "franky:10.0.0.2", "--poses", "p.toml"])
    assert (teach.robot, teach.scene, teach.camera) == (None, "mug_inclined", "realsense")
    with pytest.raises(SystemExit):  # --poses is required
        parse(["calibrate", "teach", "--arm", "franky:10.0.0.2"])


# -- teaching poses by hand ---------------------------------------------------------------------


class Guided(Borrowed):
    """The simulated world as the teach command sees it: any motion the command asks for is noted."""

    def __init__(self, world):
        super().__init__(world)
        self.commanded: list[np.ndarray] = []
        self.closed = False

    def move_camera(self, T_base_cam):
        self.commanded.append(T_base_cam)
        raise AssertionError("calibrate teach commanded the arm")

    def close(self):
        self.closed = True


def keyboard(monkeypatch, sim, answers):
    """Feed ``answers`` to input(); before each Enter the arm is guided (the sim moved directly) to
    its next pose. A pose target in place of an answer moves the arm and then answers Enter; the
    end of the list is the end of input. Returns the prompts shown and the camera poses guided to."""
    prompts, guided = [], []
    queue = list(answers)

    def answer(prompt=""):
        prompts.append(prompt)
        if not queue:
            raise EOFError
        item = queue.pop(0)
        if isinstance(item, str):
            return item
        assert sim.move_camera(item).ok  # the hand guiding, on the robot's side
        guided.append(sim.T_base_cam.copy())
        return ""

    monkeypatch.setattr("builtins.input", answer)
    return prompts, guided


def teach_args(path):
    return parse(["calibrate", "teach", "--arm", "franky:10.0.0.2", "--poses", str(path)])


@pytest.fixture(scope="module")
def taught_targets(sim_world):
    return default_handeye_poses(sim_world, 4)


@pytest.mark.slow
def test_teach_records_the_guided_camera_poses_and_never_commands_the_arm(sim_world, taught_targets, tmp_path,
                                                                          monkeypatch):  # fmt: skip
    path = tmp_path / "taught.toml"
    world = Guided(sim_world)
    prompts, guided = keyboard(monkeypatch, sim_world, [*taught_targets[:3], "q", "never read"])
    out = io.StringIO()
    assert teach_command(teach_args(path), make_world=lambda parsed: world, out=out) == 0
    assert world.commanded == [] and world.closed
    assert len(prompts) == 4  # three poses, then q ends (the answer after it is not asked for)
    assert "guiding mode" in out.getvalue() and "freedrive" in out.getvalue()
    poses = load_poses(path)
    assert len(poses) == 3
    for T, T_guided in zip(poses, guided):
        np.testing.assert_allclose(T, T_guided, atol=1e-9)  # the camera where the hand left it
    assert not np.allclose(poses[0], poses[1])
    text = out.getvalue()
    for k in (1, 2, 3):
        assert f"pose {k} recorded: " in text
    counts = [int(n) for n in re.findall(r"recorded: .* m, (\d+) markers in view", text)]
    assert len(counts) == 3 and min(counts) >= 2  # the generated poses see the table's layout
    assert "3 poses recorded, 3 in " in text and f"apvlm calibrate handeye --poses {path}" in text


@pytest.mark.slow
def test_teach_keeps_the_earlier_poses_and_the_end_of_input_finishes(sim_world, taught_targets, tmp_path,
                                                                     monkeypatch):  # fmt: skip
    path = tmp_path / "taught.json"
    earlier = taught_targets[3]
    write_poses(path, [earlier])
    world = Guided(sim_world)
    prompts, guided = keyboard(monkeypatch, sim_world, ["what?", taught_targets[0]])  # then EOF
    out = io.StringIO()
    assert teach_command(teach_args(path), make_world=lambda parsed: world, out=out) == 0
    assert world.commanded == [] and world.closed
    assert len(prompts) == 3 and "pose 2: Enter: record" in prompts[0]
    text = out.getvalue()
    assert "1 earlier poses kept" in text and "'what?' is not an answer" in text
    assert "1 poses recorded, 2 in " in text
    poses = load_poses(path)
    assert len(poses) == 2
    np.testing.assert_array_equal(poses[0], earlier)
    np.testing.assert_allclose(poses[1], guided[0], atol=1e-9)


def test_teach_without_a_pose_writes_nothing(tmp_path, monkeypatch):
    path = tmp_path / "taught.toml"
    world = Guided(object())  # nothing is read from it
    keyboard(monkeypatch, None, ["q"])
    out = io.StringIO()
    assert teach_command(teach_args(path), make_world=lambda parsed: world, out=out) == 0
    assert not path.exists() and world.closed and world.commanded == []
    assert "0 poses recorded, 0 in " in out.getvalue()


@pytest.mark.slow
def test_a_pose_without_the_board_in_view_is_recorded_with_a_warning(sim_world, tmp_path, monkeypatch):
    class Blind(Guided):
        def observe(self, *, depth=False):
            obs = sim_world.observe(depth=depth)
            return dataclasses.replace(obs, rgb=np.zeros_like(obs.rgb))

    path = tmp_path / "taught.toml"
    keyboard(monkeypatch, sim_world, [""])
    out = io.StringIO()
    assert teach_command(teach_args(path), make_world=lambda parsed: Blind(sim_world), out=out) == 0
    assert "fewer than 2 markers in view: calibrate handeye will skip it" in out.getvalue()
    assert len(load_poses(path)) == 1


def test_teach_refuses_a_bad_poses_file_before_connecting(tmp_path):
    def make_world(parsed):
        raise AssertionError("no world for bad options")

    bad = tmp_path / "bad.toml"
    bad.write_text("poses = 3\n")
    with pytest.raises(HandEyeError, match=r"bad\.toml: field 'poses'"):
        teach_command(teach_args(bad), make_world=make_world, out=io.StringIO())
    with pytest.raises(ConfigError, match="the folder .* does not exist"):
        teach_command(teach_args(tmp_path / "none" / "p.toml"), make_world=make_world, out=io.StringIO())


def test_teach_builds_the_real_world_of_the_options_with_the_drivers_robot(tmp_path, monkeypatch):
    import apvlm.app.worlds

    built = []

    def make_real_world(scene, robot, options, *, confirm=None):
        built.append((scene.name, robot, options, confirm))
        return Guided(object())  # nothing is read from it

    monkeypatch.setattr(apvlm.app.worlds, "make_real_world", make_real_world)
    keyboard(monkeypatch, None, [])
    args = parse(["calibrate", "teach", "--arm", "ur:10.0.0.3", "--camera", "usb:0", "--confirm",
                  "--poses", str(tmp_path / "p.toml")])  # fmt: skip
    assert teach_command(args, out=io.StringIO()) == 0
    [(scene, robot, options, confirm)] = built
    assert (scene, robot, options.arm, options.camera) == ("mug_inclined", "ur5e", "ur:10.0.0.3", "usb:0")
    assert confirm is None  # nothing is moved, so nothing is shown to confirm
