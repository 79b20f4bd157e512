import itertools
import tomllib

import mujoco
import numpy as np
import pytest

from apvlm.core.geometry import look_down_rotation, make_transform
from apvlm.core.scene import load_scene, scene_from_dict
from apvlm.episode.metrics import orientation_error_deg, position_error
from apvlm.world.sim.builder import DETAIL_GROUP
from apvlm.world.sim.placement import place_scene
from apvlm.world.sim.world import SimWorld


@pytest.mark.parametrize("name", ["tin_upright", "golfball_mug", "strawberry_cup"])
def test_a_look_down_view_at_a_look_down_goal_scores_oe_zero_whatever_the_seed(name):
    """The jitter yaws the objects by up to 15 deg; the goal view must not yaw with them, or a
    perfect look-down view (the only orientation the 2D and 3DD spaces have) carries ~7.5 deg of OE."""
    scene = load_scene(name)
    assert scene.goal is not None and scene.goal.euler_deg == (180.0, 0.0, 0.0)  # the file's goal looks down
    assert scene.jitter.yaw_deg > 0
    for seed in range(12):
        placement = place_scene(scene, np.random.default_rng(seed))
        look_down_there = make_transform(look_down_rotation(), placement.T_base_goal[:3, 3])
        assert orientation_error_deg(look_down_there, placement.T_base_goal) == pytest.approx(0.0, abs=1e-6)
        assert position_error(look_down_there, placement.T_base_goal) == 0.0


def test_the_goal_position_still_follows_the_jittered_target():
    scene = load_scene("mug_inclined")  # a goal off to the side of its mug: the jitter's yaw moves it
    nominal = place_scene(scene, None)
    host = scene.target.inside or scene.target.name

    def rel(p):  # the goal's position in its group's frame
        return (np.linalg.inv(p.by_name(host).T_base_obj) @ p.T_base_goal[:, 3])[:3]

    moved = 0
    for seed in range(6):
        placement = place_scene(scene, np.random.default_rng(seed))
        assert np.allclose(rel(placement), rel(nominal), atol=1e-9)
        assert np.allclose(placement.T_base_goal[:3, :3], nominal.T_base_goal[:3, :3], atol=1e-12)
        moved += not np.allclose(placement.T_base_goal[:3, 3], nominal.T_base_goal[:3, 3])
    assert moved == 6


def _packed_scene(tilt_deg: float):
    """A mug holding three marbles and a die, packed round a ring, and a box holding three
    batteries, packed in a row, both tilted about base x by ``tilt_deg``."""
    contents = "".join(
        f'[[objects]]\nname = "{name}"\nkind = "{kind}"\ninside = "{host}"\n{"target = true" if name == "m0" else ""}\n'
        for name, kind, host in [
            ("m0", "marble", "mug"),
            ("m1", "marble", "mug"),
            ("m2", "marble", "mug"),
            ("d0", "die", "mug"),
            ("b0", "aa_battery", "box"),
            ("b1", "aa_battery", "box"),
            ("b2", "aa_battery", "box"),
        ]
    )
    text = (
        'name = "packed"\nquery = "How many marbles are in the mug?"\nquery_kind = "count"\n'
        f'[[objects]]\nname = "mug"\nkind = "coffee_mug"\npos = [0.1, 0.5, 0.0]\neuler_deg = [{tilt_deg}, 0.0, 0.0]\n'
        '[[objects]]\nname = "box"\nkind = "lidded_box"\npos = [-0.2, 0.45, 0.0]\n'
        f"euler_deg = [{tilt_deg}, 0.0, 0.0]\n" + contents
    )
    return scene_from_dict(tomllib.loads(text))


@pytest.mark.slow
@pytest.mark.parametrize("tilt_deg", [0.0, 40.0, -65.0])
def test_packed_contents_do_not_intersect_each_other_their_container_or_the_table(tilt_deg):
    scene = _packed_scene(tilt_deg)
    with SimWorld(scene, "panda") as world:
        model, data = world.model, world.data
        parts = {  # the geoms that collide, not the drawn details
            name: [int(g) for g in np.flatnonzero((model.geom_bodyid == body) & (model.geom_group != DETAIL_GROUP))]
            for name, body in world.built.object_bodies.items()
        }
        parts["table"] = [model.geom("table").id]
        for content in (o for o in scene.objects if o.inside is not None):
            others = [o.name for o in scene.objects if o.name != content.name and o.inside in (content.inside, None)]
            for other in [*others, "table"]:
                for g, h in itertools.product(parts[content.name], parts[other]):
                    distance = mujoco.mj_geomDistance(model, data, g, h, 0.05, None)
                    assert distance > 0.0, f"{content.name} meets {other} (geoms {g}, {h}: {distance:.5f} m)"
