"""The real-arm options `apvlm run`, `apvlm robot check` and `apvlm calibrate handeye` share."""

from __future__ import annotations

import argparse

import pytest

from apvlm.cli.hardware import add_hardware_arguments, add_robot_arguments, hardware_options
from apvlm.core.errors import ConfigError


def parse(argv: list[str], **kwargs) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="apvlm")
    add_hardware_arguments(parser, **kwargs)
    return parser.parse_args(argv)


def test_no_arm_simulates_and_arm_options_without_an_arm_are_refused():
    assert hardware_options(parse([])) is None
    with pytest.raises(ConfigError, match="--markers, --dry-run set up a real arm: give --arm"):
        hardware_options(parse(["--markers", "table.toml", "--dry-run"]))


def test_a_real_camera_needs_a_handeye_file_unless_calibrating_it(tmp_path):
    args = parse(["--arm", "franky:10.0.0.2", "--camera", "realsense"])
    with pytest.raises(ConfigError, match="--camera realsense needs --handeye FILE"):
        hardware_options(args)
    options = hardware_options(args, need_handeye=False)
    assert options is not None and (options.camera, options.handeye) == ("realsense", None)
    handeye = tmp_path / "handeye.toml"
    handeye.write_text("")
    options = hardware_options(parse(["--arm", "ur:10.0.0.3", "--camera", "usb:0", "--handeye", str(handeye)]))
    assert options is not None and options.handeye == handeye and options.driver == "ur"


def test_the_camera_default_and_a_required_arm_are_the_commands_choice():
    assert parse([]).camera == "twin"
    assert parse(["--arm", "ur:h"], camera="realsense", arm_required=True).camera == "realsense"
    with pytest.raises(SystemExit):
        parse([], arm_required=True)
    parser = argparse.ArgumentParser(prog="apvlm")
    add_robot_arguments(parser.add_subparsers(dest="command").add_parser("robot"), ("fr3",))
    with pytest.raises(SystemExit):  # robot check runs on a real arm only
        parser.parse_args(["robot", "check"])
    assert parser.parse_args(["robot", "check", "--arm", "franky:h"]).arm == "franky:h"


def test_the_confirm_preview_marks_the_target_or_points_to_it():
    import numpy as np

    from apvlm.cli.hardware import preview_image
    from apvlm.core.geometry import look_down_rotation, make_transform
    from apvlm.perception.camera import Intrinsics, project_points
    from apvlm.world.protocol import Observation
    from apvlm.world.real.safety import MotionPreview

    K = Intrinsics.from_fovy(width=320, height=240, fovy_deg=45.0)
    here = make_transform(look_down_rotation(), [0.0, 0.3, 0.8])
    obs = Observation(rgb=np.zeros((240, 320, 3), np.uint8), depth=None, T_base_cam=here, intrinsics=K, q=np.zeros(7))

    def preview(target):
        T = make_transform(look_down_rotation(), target)
        return preview_image(MotionPreview(T, np.array([here[:3, 3], target]), np.zeros((2, 7)), 0.3, obs))

    inside = [0.05, 0.35, 0.2]
    image = preview(inside)
    (u, v), *_ = project_points(np.array([inside]), here, K)[0]
    assert tuple(image[int(round(v)), int(round(u))]) == (0, 0, 255), "a red cross on the target (BGR)"
    off = preview([0.0, 1.5, 0.2])
    red = np.all(off == (0, 0, 255), axis=-1)
    rows = np.nonzero(red.any(axis=1))[0]
    assert red.sum() > 100 and rows.min() < 120 < rows.max(), "an arrow from the centre up the image"
