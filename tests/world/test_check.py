"""check_world passes SimWorld on every robot and catches worlds that break the contract."""

import numpy as np
import pytest

from apvlm.core.errors import ApvlmError
from apvlm.core.scene import load_scene
from apvlm.world import Motion, Observation, WorldCheckError, check_world
from apvlm.world.sim.world import SimWorld

SCENE = "golfball_mug"
MUJOCO_AXES = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV camera frame -> MuJoCo's (y up, -z forward)


class Wrapped:
    """A world that behaves like the one it wraps except where a subclass breaks it."""

    def __init__(self, world):
        self._world = world

    def __getattr__(self, name):
        return getattr(self._world, name)


class MujocoAxesPose(Wrapped):
    """Reports camera poses in MuJoCo's camera axes instead of OpenCV's, consistently."""

    @property
    def T_base_home(self):
        return self._world.T_base_home @ MUJOCO_AXES

    @property
    def T_base_cam(self):
        return self._world.T_base_cam @ MUJOCO_AXES

    def observe(self, *, depth=False):
        obs = self._world.observe(depth=depth)
        return Observation(obs.rgb, obs.depth, obs.T_base_cam @ MUJOCO_AXES, obs.intrinsics, obs.q)


class RaisesOnRefusal(Wrapped):
    """Raises instead of returning a refused Motion."""

    def move_camera(self, T_base_cam):
        motion = self._world.move_camera(T_base_cam)
        if not motion.ok:
            raise RuntimeError(f"cannot move: {motion.reason}")
        return motion


class ChecksByMoving(Wrapped):
    """check_camera really moves the arm there."""

    def check_camera(self, T_base_cam):
        from apvlm.world import PlanCheck

        motion = self._world.move_camera(T_base_cam)
        return PlanCheck(motion.ok, motion.reason)


class HalfSizeImage(Wrapped):
    def observe(self, *, depth=False):
        obs = self._world.observe(depth=depth)
        return Observation(np.ascontiguousarray(obs.rgb[::2, ::2]), None, obs.T_base_cam, obs.intrinsics, obs.q)


class DepthUnasked(Wrapped):
    """Renders depth at every observation, asked for or not."""

    def observe(self, *, depth=False):
        return self._world.observe(depth=True)


class ForgetsHome(Wrapped):
    """go_home answers ok without moving."""

    def go_home(self):
        return Motion(True, None, np.empty((0, 3)), 0.0, 0.0)


class ApproachElsewhere(Wrapped):
    """Its approach to the home view ends 5 cm beside it."""

    def approach_path(self):
        return self._world.approach_path() + np.array([0.05, 0.0, 0.0])


class NoisyCamera(Wrapped):
    """Sensor noise from a generator not seeded by the trial: two same-seed worlds differ."""

    def observe(self, *, depth=False):
        obs = self._world.observe(depth=depth)
        noise = np.random.default_rng().integers(0, 2, obs.rgb.shape, dtype=np.uint8)
        return Observation(obs.rgb ^ noise, obs.depth, obs.T_base_cam, obs.intrinsics, obs.q)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "fr3", "ur5e"])
def test_simworld_passes_on_both_robots(world_factory, robot):
    world = world_factory(SCENE, robot, seed=3)
    check_world(world, factory=lambda seed: SimWorld(load_scene(SCENE), robot, seed=seed), seed=3)
    assert np.allclose(world.T_base_cam, world.T_base_home, atol=1e-3)  # left at home


@pytest.mark.parametrize(
    "broken, check, words",
    [
        (MujocoAxesPose, "frames", "OpenCV axes"),
        (RaisesOnRefusal, "refusal", "RuntimeError"),
        (ChecksByMoving, "check without moving", "camera moved"),
        (HalfSizeImage, "observation", "(480, 640, 3) uint8"),
        (DepthUnasked, "observation", "depth None unless asked for"),
        (ForgetsHome, "home", "after go_home()"),
        (ApproachElsewhere, "approach", "ends 50.0 mm from the home view"),
    ],
)
def test_a_broken_world_fails_the_check_that_names_it(world_factory, broken, check, words):
    world = world_factory(SCENE, "panda", seed=3)
    world.go_home()
    try:
        with pytest.raises(WorldCheckError) as caught:
            check_world(broken(world))
    finally:
        world.go_home()
    message = str(caught.value)
    assert message.startswith(f"world check {check!r} failed:") and words in message, message
    assert isinstance(caught.value, ApvlmError) and "\n" not in message


@pytest.mark.slow
def test_a_world_whose_images_are_not_seeded_fails_determinism(world_factory):
    world = world_factory(SCENE, "panda", seed=3)
    with pytest.raises(WorldCheckError, match="'seed determinism' failed: two worlds made with seed 3 differ at home"):
        check_world(world, factory=lambda seed: NoisyCamera(SimWorld(load_scene(SCENE), "panda", seed=seed)), seed=3)
