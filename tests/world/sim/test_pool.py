"""A closed world's model and renderers, taken by the next world of its scene: the same model
arrays, renders and plans as a fresh compile, and a pool that keeps one set per kind."""

import dataclasses
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from apvlm.core.geometry import look_at_rotation, make_transform
from apvlm.core.scene import load_scene
from apvlm.perception.marker_layout import default_layout
from apvlm.world.sim.models import resolve_model
from apvlm.world.sim.pool import POOL, ModelPool, model_kind
from apvlm.world.sim.robots import CameraConfig, robot_spec, with_mount
from apvlm.world.sim.world import SimWorld


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of ``model``, and its statistics."""
    arrays = {}
    for name in dir(model):
        value = getattr(model, name, None) if not name.startswith("_") else None
        if isinstance(value, np.ndarray):
            arrays[name] = value.copy()
    stat = model.stat
    for name in ("center", "extent", "meansize", "meanmass", "meaninertia"):
        arrays[f"stat.{name}"] = np.array(getattr(stat, name))
    return arrays


def differing(a: mujoco.MjModel, b: mujoco.MjModel) -> list[str]:
    x, y = model_arrays(a), model_arrays(b)
    assert x.keys() == y.keys()
    return [
        k for k in x if x[k].shape != y[k].shape or not np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind == "f")
    ]


SIDE_VIEW = make_transform(look_at_rotation([0.4, 0.0, 0.5], [0.0, 0.45, 0.0]), [0.4, 0.0, 0.5])


@pytest.mark.slow
@pytest.mark.parametrize(("name", "robot"), [("lego_cup_inclined", "ur5e"), ("tin_upright", "ur5")])
def test_a_pooled_world_is_a_fresh_world_of_its_trial(name, robot):
    scene = load_scene(name)
    POOL.clear()
    first = SimWorld(scene, robot, seed=3)
    first.render_view(SIDE_VIEW)  # moves the free camera in the model
    first.target_pixels(SIDE_VIEW, downscale=8)
    model, renderer = first.model, first.renderer
    first.close()
    for seed in (4, 7):
        pooled = SimWorld(scene, robot, seed=seed)
        fresh = SimWorld(scene, robot, seed=seed)  # the pooled one holds the set: this one compiles
        try:
            assert pooled.model is model and pooled.renderer is renderer
            assert fresh.model is not model
            assert differing(pooled.model, fresh.model) == []
            assert np.array_equal(pooled.q, fresh.q)
            assert np.array_equal(pooled.observe().rgb, fresh.observe().rgb)
            view, other = pooled.render_view(SIDE_VIEW, depth=True), fresh.render_view(SIDE_VIEW, depth=True)
            assert np.array_equal(view.rgb, other.rgb) and np.array_equal(view.depth, other.depth)
            assert pooled.visible_pixels(SIDE_VIEW) == fresh.visible_pixels(SIDE_VIEW)
            assert pooled.target_pixels(SIDE_VIEW, downscale=8) == fresh.target_pixels(SIDE_VIEW, downscale=8)
            a, b = pooled.plan_camera(pooled.T_base_goal), fresh.plan_camera(fresh.T_base_goal)
            assert a.reason == b.reason and np.array_equal(a.q_path, b.q_path)
            assert pooled.trial_key == fresh.trial_key
        finally:
            pooled.close()  # kept for the next seed
            fresh.close()  # one of the kind is kept already: closed
    POOL.clear()


class Renderers:
    """What a pool closes: counts its closes."""

    def __init__(self) -> None:
        self.closed = 0

    def close(self) -> None:
        self.closed += 1


def test_the_pool_keeps_one_set_per_kind_for_the_kinds_returned_last():
    pool = ModelPool(size=2)
    a, b, c, second_a = Renderers(), Renderers(), Renderers(), Renderers()
    pool.give_back("a", a)
    pool.give_back("a", second_a)  # one kept per kind: the second is closed
    assert second_a.closed == 1
    pool.give_back("b", b)
    pool.give_back("c", c)  # beyond the size: the kind returned first is closed
    assert a.closed == 1
    assert pool.take("b") is b and pool.take("b") is None  # taken: the caller's now
    assert pool.take("a") is None
    pool.clear()
    assert c.closed == 1 and b.closed == 0 and pool.take("c") is None


def test_a_kind_the_pool_does_not_hold_first_closes_the_sets_its_own_would_push_out():
    pool = ModelPool(size=2)
    a, b = Renderers(), Renderers()
    pool.give_back("a", a)
    pool.give_back("b", b)
    assert pool.take("c") is None  # the pool is full: "a", returned first, goes now
    assert a.closed == 1 and b.closed == 0
    assert pool.take("b") is b  # a kind it holds: nothing closed
    assert pool.take("d") is None and b.closed == 0  # room for "d" already


def test_the_kind_names_the_scene_robot_model_camera_and_marker_poses():
    scene, robot, mjcf = load_scene("tin_upright"), robot_spec("ur5"), resolve_model("ur5e")
    camera, layout = with_mount(CameraConfig(), robot), default_layout()
    kind = model_kind(scene, robot, mjcf, camera=camera, markers=layout)
    assert model_kind(load_scene("tin_upright"), robot, mjcf, camera=camera, markers=default_layout()) == kind
    moved = dataclasses.replace(layout.markers[0], T_base_marker=make_transform(np.eye(3), [0.0, 0.0, 0.001]))
    others = [
        model_kind(load_scene("mug_inclined"), robot, mjcf, camera=camera, markers=layout),
        model_kind(scene, robot_spec("ur5e"), mjcf, camera=camera, markers=layout),
        model_kind(scene, robot, resolve_model("panda"), camera=camera, markers=layout),
        model_kind(scene, robot, mjcf, camera=dataclasses.replace(camera, width=320), markers=layout),
        model_kind(
            scene, robot, mjcf, camera=camera, markers=dataclasses.replace(layout, markers=(moved, *layout.markers[1:]))
        ),
    ]
    assert kind not in others and len(set(others)) == len(others)


_AT_EXIT = """
import mujoco.egl
from apvlm.core.scene import load_scene
from apvlm.world.sim.render import SceneRenderer
from apvlm.world.sim.world import SimWorld

close = SceneRenderer.close


def close_and_tell(self):
    print("closed with the display", "there" if mujoco.egl.EGL_DISPLAY is not None else "gone", flush=True)
    close(self)


SceneRenderer.close = close_and_tell
SimWorld(load_scene("tin_upright"), "ur5e", seed=0).close()  # the pool keeps its renderer
print("exiting", flush=True)
"""


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("MUJOCO_GL") != "egl", reason="the EGL display's exit handler")
def test_the_pool_closes_its_renderers_at_exit_before_the_egl_display_goes(tmp_path):
    done = subprocess.run([sys.executable, "-c", _AT_EXIT], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "exiting" and len(lines) > 1  # closed at exit, not before
    assert set(lines[1:]) == {"closed with the display there"}
