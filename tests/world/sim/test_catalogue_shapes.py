"""Catalogue kinds in a world: they build, collide as few primitives, and render with texture detail.

Texture detail is measured as the mean absolute 3 x 3 Laplacian of the grey image over the
target's pixels (its segmentation mask in both renders, eroded by 3 px so that its outline does
not count), from a free camera 0.14 m from it. The kind as built must show at least twice the
detail of a flat-shaded version of the same shape (its collision primitives in its colour, the
way a geometric kind is drawn) and at least 3 grey levels more. Measured when this was written:
2.7x to 20x and 4.4 to 47 grey levels more (the eraser, battery and golf ball least; the
strawberry, screw and key most).
"""

from __future__ import annotations

import warnings

import cv2
import mujoco
import numpy as np
import pytest

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.geometry import look_at_rotation, make_transform
from apvlm.core.scene import scene_from_dict
from apvlm.world.sim.builder import COLLISION_GROUP, DETAIL_GROUP, FREE_CAMERA
from apvlm.world.sim.pool import POOL
from apvlm.world.sim.world import SimWorld

CONTENTS = [k.name for k in CATALOGUE.values() if k.role == "content"]
CONTAINERS = [k.name for k in CATALOGUE.values() if k.role == "container"]
_CONTAINER_SPOTS = [(-0.27, 0.62), (-0.09, 0.62), (0.09, 0.62), (0.27, 0.62), (-0.2, 0.47), (0.0, 0.47), (0.2, 0.47)]


def _spot(i: int) -> tuple[float, float]:
    return -0.25 + 0.09 * (i % 6), 0.29 + 0.06 * (i // 6)


@pytest.fixture(scope="module")
def gallery():
    """Every catalogue kind on one wooden table: the contents in two rows, the containers behind."""
    objects = [
        {"name": kind, "kind": kind, "pos": [*_spot(i), 0.0], "euler_deg": [0, 0, 20], "target": i == 0}
        for i, kind in enumerate(CONTENTS)
    ]
    objects += [{"name": kind, "kind": kind, "pos": [*xy, 0.0]} for kind, xy in zip(CONTAINERS, _CONTAINER_SPOTS)]
    scene = scene_from_dict(
        {"name": "gallery", "query": "What is it?", "table": "wood", "objects": objects, "jitter": {"pos_m": 0.0}}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        world = SimWorld(scene, "panda")
    yield world
    world.close()


@pytest.mark.slow
def test_every_catalogue_kind_builds_and_collides_only_as_primitives(gallery):
    model = gallery.model
    mujoco.mj_step(model, gallery.data)
    assert sum(w.number for w in gallery.data.warning) == 0
    assert gallery.planner.contacts(gallery.q) == []
    objects = set(gallery.built.object_bodies.values())
    on_objects = np.isin(model.geom_bodyid, list(objects))
    collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    assert not np.any(on_objects & collides & mesh), "a mesh of an object collides"
    assert np.all(model.geom_group[on_objects & mesh] == DETAIL_GROUP)
    for kind in CATALOGUE:  # a content is hidden as it collides; every kind is drawn by its details
        geoms = model.geom_bodyid == gallery.built.object_bodies[kind]
        assert np.any(geoms & ~collides & (model.geom_group == DETAIL_GROUP)), kind
        if kind in CONTENTS:
            assert np.all(model.geom_group[geoms & collides] == COLLISION_GROUP), kind


def _detail(rgb: np.ndarray, mask: np.ndarray) -> float:
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return float(np.abs(cv2.Laplacian(grey, cv2.CV_32F, ksize=3))[mask].mean())


@pytest.mark.slow
@pytest.mark.parametrize("kind", CONTENTS)
def test_each_content_kind_shows_texture_detail_beyond_a_flat_shaded_version(gallery, kind):
    model, data = gallery.model, gallery.data
    x, y = _spot(CONTENTS.index(kind))
    eye = np.array([x, y - 0.08, 0.12])
    T_base_cam = make_transform(look_at_rotation(eye, np.array([x, y, 0.01])), eye)
    flat = mujoco.MjvOption()
    flat.geomgroup[DETAIL_GROUP], flat.geomgroup[COLLISION_GROUP] = 0, 1
    body = gallery.built.object_bodies[kind]
    renderer = mujoco.Renderer(model, height=480, width=640)
    images, masks = [], []
    try:
        for option in (mujoco.MjvOption(), flat):
            gallery.renderer.place_free_camera(data, T_base_cam)
            renderer.update_scene(data, camera=FREE_CAMERA, scene_option=option)
            images.append(renderer.render().copy())
            renderer.enable_segmentation_rendering()
            renderer.update_scene(data, camera=FREE_CAMERA, scene_option=option)
            seg = renderer.render()
            renderer.disable_segmentation_rendering()
            ids, types = seg[..., 0], seg[..., 1]
            is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
            mask = np.zeros(ids.shape, dtype=bool)
            mask[is_geom] = model.geom_bodyid[ids[is_geom]] == body
            masks.append(mask)
    finally:
        renderer.close()
    inner = cv2.erode((masks[0] & masks[1]).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    assert inner.sum() >= 1000, f"{kind} is barely in view"
    built, shaded = _detail(images[0], inner), _detail(images[1], inner)
    assert built >= 2.0 * shaded and built >= shaded + 3.0, (kind, built, shaded)


@pytest.mark.slow
def test_a_pooled_catalogue_world_is_a_fresh_world_of_its_trial():
    scene = scene_from_dict(
        {
            "name": "ball_in_jar",
            "query": "What is in the jar?",
            "table": "cloth",
            "objects": [
                {"name": "jar", "kind": "glass_jar", "pos": [0.1, 0.45, 0.0], "euler_deg": [-30.0, 0.0, 0.0]},
                {"name": "ball", "kind": "golf_ball", "inside": "jar", "target": True},
            ],
        }
    )
    POOL.clear()
    first = SimWorld(scene, "panda", seed=1)
    model = first.model
    first.close()
    pooled, fresh = SimWorld(scene, "panda", seed=2), SimWorld(scene, "panda", seed=2)
    try:
        a, b = pooled.model, fresh.model
        assert a is model and b is not model
        names = [n for n in dir(a) if not n.startswith("_") and isinstance(getattr(a, n, None), np.ndarray)]
        assert [n for n in names if not np.array_equal(getattr(a, n), getattr(b, n), equal_nan=True)] == []
        assert np.array_equal(pooled.observe().rgb, fresh.observe().rgb)
    finally:
        pooled.close()
        fresh.close()
        POOL.clear()
