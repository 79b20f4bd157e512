"""Frustum culling leaves every pixel as the full scene renders it, and leaves geoms out."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.world.sim.render import SceneRenderer


def _full_scene(renderer: mujoco.Renderer, world, camera: int, mode: str) -> np.ndarray:
    """What MuJoCo renders from ``camera`` with every geom in the scene (no culling)."""
    if mode == "depth":
        renderer.enable_depth_rendering()
    elif mode == "segmentation":
        renderer.enable_segmentation_rendering()
    try:
        renderer.update_scene(world.data, camera=camera)
        image = renderer.render().copy()
    finally:
        renderer.disable_depth_rendering()
        renderer.disable_segmentation_rendering()
    if mode != "segmentation":
        return image
    ids, types = image[..., 0], image[..., 1]
    is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
    bodies = np.full(ids.shape, -1, dtype=np.int32)
    bodies[is_geom] = world.model.geom_bodyid[ids[is_geom]]
    return bodies


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_culled_renders_equal_the_full_scene_pixel_for_pixel(world_factory, robot):
    world = world_factory("mug_inclined", robot, seed=1)
    ours: SceneRenderer = world.renderer
    full = mujoco.Renderer(world.model, height=ours.height, width=ours.width)
    rng = np.random.default_rng(0)
    q_home = world.q
    left_out = []
    try:
        for _ in range(12):
            # the arm anywhere near home (links beside and in front of the wrist camera), and a
            # free camera anywhere over the table
            q = q_home.copy()
            arm = world.built.qpos_ids
            q[arm] += rng.uniform(-0.8, 0.8, len(arm))
            world.set_arm_joints(q[arm])
            T = make_transform(
                look_down_rotation(rot_x_rad=rng.uniform(-1.2, 1.2)),
                [rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.9), rng.uniform(0.1, 1.0)],
            )
            for T_base_cam in (None, T):
                rgb = ours.rgb(world.data, T_base_cam)
                left_out.append(full.model.ngeom - ours._scene.ngeom)
                camera = ours._wrist if T_base_cam is None else ours._free  # placed by ours.rgb
                np.testing.assert_array_equal(rgb, _full_scene(full, world, camera, "rgb"))
                np.testing.assert_array_equal(
                    ours.depth(world.data, T_base_cam), _full_scene(full, world, camera, "depth")
                )
                np.testing.assert_array_equal(
                    ours.body_ids(world.data, T_base_cam), _full_scene(full, world, camera, "segmentation")
                )
    finally:
        full.close()
        world.set_arm_joints(q_home[world.built.qpos_ids])
    hidden = int(np.count_nonzero(world.model.geom_group >= 3))  # collision geoms, never in a scene
    assert max(left_out) > hidden, "some visible geoms were out of view and left out"


def test_culling_restores_the_geom_groups(world_factory):
    world = world_factory("mug_inclined")
    groups = world.model.geom_group.copy()
    world.renderer.rgb(world.data)
    np.testing.assert_array_equal(world.model.geom_group, groups)


@pytest.mark.slow
def test_a_renderer_sharing_the_contexts_renders_what_one_of_its_own_renders(world_factory):
    world = world_factory("mug_inclined", "panda", seed=2)
    shared = SceneRenderer(world.model, width=80, height=60, share=world.renderer)
    own = SceneRenderer(world.model, width=80, height=60)
    T = make_transform(look_down_rotation(rot_x_rad=0.4), [0.1, 0.4, 0.6])
    try:
        for T_base_cam in (None, T):
            world.renderer.rgb(world.data)  # the full-size renderer draws between the small one's frames
            np.testing.assert_array_equal(shared.rgb(world.data, T_base_cam), own.rgb(world.data, T_base_cam))
            np.testing.assert_array_equal(shared.depth(world.data, T_base_cam), own.depth(world.data, T_base_cam))
            ids = shared.body_ids(world.data, T_base_cam)
            np.testing.assert_array_equal(ids, own.body_ids(world.data, T_base_cam))
            assert ids.shape == (60, 80) and (ids >= 0).any()
    finally:
        own.close()
        shared.close()  # frees nothing: the world's renderer still renders
    assert world.renderer.rgb(world.data).shape == (480, 640, 3)
    with pytest.raises(RuntimeError, match="closed"):
        shared.rgb(world.data)


def test_a_renderer_shares_the_contexts_of_its_own_model_only(world_factory):
    world = world_factory("mug_inclined")
    other = world_factory("tin_upright")
    with pytest.raises(ConfigError, match="same model"):
        SceneRenderer(other.model, width=80, height=60, share=world.renderer)
    with pytest.raises(ConfigError, match="offscreen buffer"):
        SceneRenderer(world.model, width=4000, height=60)
