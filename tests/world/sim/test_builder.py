"""Building the MuJoCo model: what it refuses."""

import mujoco
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.scene import load_scene
from apvlm.perception.marker_layout import default_layout
from apvlm.world.sim.builder import WRIST_CAMERA, build_model
from apvlm.world.sim.models import resolve_model
from apvlm.world.sim.placement import place_scene
from apvlm.world.sim.robots import CameraConfig, robot_spec, with_mount


def test_a_camera_without_its_mount_is_a_config_error_naming_the_fix():
    robot = robot_spec("panda")
    placement = place_scene(load_scene("tin_upright"))
    with pytest.raises(ConfigError, match=r"mount is not set.*with_mount"):
        build_model(resolve_model("panda"), robot, placement, camera=CameraConfig(), markers=default_layout())
    built = build_model(
        resolve_model("panda"), robot, placement, camera=with_mount(CameraConfig(), robot), markers=default_layout()
    )
    assert mujoco.mj_name2id(built.model, mujoco.mjtObj.mjOBJ_CAMERA, WRIST_CAMERA) >= 0
