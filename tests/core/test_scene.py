import mujoco
import numpy as np
import pytest

from apvlm.core.errors import SceneError
from apvlm.core.scene import load_scene, packaged_scenes
from apvlm.world.sim.objects import support_min_z
from apvlm.world.sim.placement import place_scene

PAPER_SCENES = ["tin_upright", "mug_inclined", "golfball_mug", "strawberry_cup", "lego_cup_inclined"]

GOOD = """
name = "t"
query = "What is inside the mug?"
answers = ["ball"]
[[objects]]
name = "mug"
kind = "mug"
pos = [0.0, 0.5, 0.0]
[[objects]]
name = "ball"
kind = "ball"
inside = "mug"
target = true
"""


def test_packaged_scenes_are_the_papers():
    assert set(PAPER_SCENES) <= set(packaged_scenes())
    for name in PAPER_SCENES:
        scene = load_scene(name)
        assert scene.target.inside is not None, "every paper scene hides its target in a container"


@pytest.mark.parametrize(
    "edit, field",
    [
        (('kind = "mug"', 'kind = "teapot"'), "objects[0].kind"),
        (('inside = "mug"', 'inside = "jug"'), "objects[1].inside"),
        (("pos = [0.0, 0.5, 0.0]", "pos = [0.0, 0.5]"), "objects[0].pos"),
        (('kind = "ball"', 'kind = "ball"\nsize = { edge = 0.1 }'), "size: unknown key"),
        (('kind = "ball"', 'kind = "ball"\nsize = { radius = -0.1 }'), "must be positive"),
        (
            ('kind = "ball"', 'kind = "ball"\nsize = { radius = 1e6 }'),
            "objects[1]: size: ['radius'] must be positive numbers from 0.001 to 0.3 m",
        ),
        (("target = true", "target = false"), "exactly one object must have target"),
        (('answers = ["ball"]', "answers = []"), "answers"),
        (('name = "t"', 'name = "t"\ncolour = 3'), "colour"),
        (('query = "What is inside the mug?"', 'query = "What'), "invalid TOML"),
    ],
)
def test_bad_scene_files_name_the_field(tmp_path, edit, field):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(*edit))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert field in message and "\n" not in message
    assert str(path) in message


# The mug at (0, 0.5) holds the ball; a box stands beside it at (0.2, 0.5).
ROOM = (
    GOOD
    + """
[[objects]]
name = "box"
kind = "box"
pos = [0.2, 0.5, 0.0]
"""
)


@pytest.mark.parametrize(
    "edit, message",
    [
        # objects that cut into each other, and the same when the jitter can bring them together
        (
            ("pos = [0.2, 0.5, 0.0]", "pos = [0.05, 0.5, 0.0]"),
            "objects[2].pos: the box 'box' overlaps objects[0] 'mug'",
        ),
        (
            ("pos = [0.2, 0.5, 0.0]", "pos = [0.12, 0.5, 0.0]"),
            "objects[2].pos: the box 'box' overlaps objects[0] 'mug' when jittered",
        ),
        # off the table, out of reach, under the arm
        (
            ("pos = [0.0, 0.5, 0.0]", "pos = [5.0, -3.0, 0.0]"),
            "objects[0].pos: 5.83 m from the robot's base (jitter 0.02 m); an object stands 0.2 to 0.7 m",
        ),
        (("pos = [0.0, 0.5, 0.0]", "pos = [0.0, 0.1, 0.0]"), "objects[0].pos: 0.1 m from the robot's base"),
        (
            ("pos = [0.0, 0.5, 0.0]", "pos = [0.0, -0.27, 0.0]"),
            "objects[0].pos: the mug reaches off the table top (x -0.75 to 0.75 m, y -0.3 to 0.9 m)",
        ),
        # below the table, floating
        (("pos = [0.0, 0.5, 0.0]", "pos = [0.0, 0.5, -0.1]"), "objects[0].pos[2]: -0.1 m puts the mug below the table"),
        (("pos = [0.0, 0.5, 0.0]", "pos = [0.0, 0.5, 0.5]"), "objects[0].pos[2]: 0.5 m leaves the mug floating"),
        # a ball larger than its mug, or taller than it is deep; two contents that do not fit side by side
        (
            ('inside = "mug"', 'inside = "mug"\nsize = { radius = 0.05 }'),
            "objects[1].size: the ball (0.05 m from its axis) does not fit in 'mug'",
        ),
        (
            ('kind = "mug"', 'kind = "mug"\nsize = { height = 0.03 }'),
            "objects[1].size: the ball (0.0428 m high) is taller than 'mug' is deep",
        ),
        (
            ('kind = "mug"', 'kind = "mug"\nsize = { wall = 0.05 }'),
            "objects[0].size: a wall of 0.05 m leaves the mug no cavity",
        ),
        (
            (
                '[[objects]]\nname = "box"',
                '[[objects]]\nname = "cube"\nkind = "cube"\ninside = "mug"\n[[objects]]\nname = "box"',
            ),
            "objects[2].inside: the 2 objects inside 'mug', packed on its floor, reach 0.0407 m from its axis",
        ),
        # a target in no container while the query asks what is inside one
        (
            ('inside = "mug"\ntarget = true', "pos = [-0.2, 0.5, 0.0]\ntarget = true"),
            "objects[1].inside: the query asks about 'mug', but the target 'ball' is in no container",
        ),
        # numbers that are not finite
        (("pos = [0.0, 0.5, 0.0]", "pos = [nan, 0.5, 0.0]"), "objects[0].pos[0]: Input should be a finite number"),
        (
            ("pos = [0.0, 0.5, 0.0]", "pos = [0.0, 0.5, 0.0]\neuler_deg = [0.0, inf, 0.0]"),
            "objects[0].euler_deg[1]: Input should be a finite number",
        ),
        (
            ('kind = "ball"', 'kind = "ball"\nsize = { radius = nan }'),
            "objects[1].size.radius: Input should be a finite number",
        ),
        (
            ('kind = "mug"', 'kind = "mug"\nrgba = [nan, 0.0, 0.0, 1.0]'),
            "objects[0].rgba: each component must lie in [0, 1]",
        ),
        (
            ("target = true", "target = true\n[goal]\npos = [0.0, nan, 0.3]"),
            "goal.pos[1]: Input should be a finite number",
        ),
        (("target = true", "target = true\n[jitter]\npos_m = nan"), "jitter.pos_m: Input should be a finite number"),
        # an object with neither a place on the table nor a container
        (("pos = [0.0, 0.5, 0.0]\n", ""), "objects[0].pos: missing; an object on the table needs pos = [x, y, z]"),
        # a goal view out of the arms' reach: too far, off the table, too high, in the table
        (
            ("target = true", "target = true\n[goal]\npos = [0.5, 0.52, 0.3]"),
            "goal.pos: 0.721 m from the robot's base (jitter 0.02 m); the goal view stands at most 0.7 m from it",
        ),
        (
            ("target = true", "target = true\n[goal]\npos = [5.0, 0.52, 0.3]"),
            "goal.pos: (5, 0.52) m is not over the table top (x -0.75 to 0.75 m, y -0.3 to 0.9 m) when jittered",
        ),
        (
            ("target = true", "target = true\n[goal]\npos = [0.1, 0.5, 0.9]"),
            "goal.pos[2]: 0.9 m above the table; the goal view is 0.03 to 0.4 m above it, within the arms' reach",
        ),
        (("target = true", "target = true\n[goal]\npos = [0.1, 0.5, 0.0]"), "goal.pos[2]: 0 m above the table"),
    ],
)
def test_scenes_that_cannot_be_what_they_say_are_refused_naming_the_field(tmp_path, edit, message):
    assert edit[0] in ROOM
    path = tmp_path / "bad.toml"
    path.write_text(ROOM.replace(*edit, 1))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"scene {path}: {message}"), str(info.value)
    assert "\n" not in str(info.value)


def test_a_scene_holds_a_bounded_number_of_objects(tmp_path):
    # 1000 objects passed the check, then hit MuJoCo's limit of 1000 materials in the simulator.
    cubes = "".join(
        f'[[objects]]\nname = "c{i}"\nkind = "cube"\npos = [{-0.6 + 0.04 * (i % 30):.2f}, {0.3 + 0.04 * (i // 30):.2f}, 0.0]\n'
        f"size = {{ edge = 0.01 }}\n{'target = true' if i == 0 else ''}\n"
        for i in range(1000)
    )
    path = tmp_path / "many.toml"
    path.write_text('name = "many"\nquery = "Which cube?"\nanswers = ["cube"]\n' + cubes)
    with pytest.raises(SceneError, match=r"many.toml: objects: a scene holds at most 32 objects \(found 1000\)$"):
        load_scene(path)


def test_the_room_scene_and_the_tests_scenes_keep_the_rules(tmp_path):
    path = tmp_path / "room.toml"
    path.write_text(ROOM)
    assert [o.name for o in load_scene(path).objects] == ["mug", "ball", "box"]


def test_a_scene_file_that_is_not_utf8_is_one_line(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace("What is", "Qu\xe9 es").encode("latin-1"))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value) == f"scene {path}: not UTF-8 text (byte 23 is 0xe9)"


def test_unknown_scene_name_lists_the_packaged_ones():
    with pytest.raises(SceneError, match="mug_inclined"):
        load_scene("no_such_scene")


def test_good_file_loads_by_path(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    assert load_scene(path).target.name == "ball"


def _min_z(placed):
    return min(support_min_z(p, placed.T_base_obj[:3, :3], placed.T_base_obj[:3, 3]) for p in placed.shape.parts)


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_objects_rest_on_the_table_and_contents_sit_inside(name):
    scene = load_scene(name)
    placement = place_scene(scene, np.random.default_rng(3))
    for placed in placement.objects:
        if placed.spec.inside is None:
            assert abs(_min_z(placed)) < 1e-9, f"{placed.spec.name} floats or sinks"
        else:
            host = placement.by_name(placed.spec.inside)
            # the content's centre lies inside the host's cavity, in the host's frame
            centre = placed.T_base_obj @ np.array([0, 0, placed.shape.half_height, 1.0])
            local = np.linalg.inv(host.T_base_obj) @ centre
            assert np.hypot(local[0], local[1]) < host.shape.inner_radius
            assert host.shape.cavity_floor < local[2] < host.shape.opening_height


@pytest.mark.slow
def test_contents_do_not_intersect_their_container(world_factory):
    for name in ["mug_inclined", "lego_cup_inclined", "strawberry_cup"]:
        world = world_factory(name)
        model, data = world.model, world.data
        target = world.built.object_bodies[world.scene.target.name]
        host = world.built.object_bodies[world.scene.target.inside]
        table = model.geom("table").id
        for g in np.flatnonzero(model.geom_bodyid == target):
            for h in [*np.flatnonzero(model.geom_bodyid == host), table]:
                distance = mujoco.mj_geomDistance(model, data, int(g), int(h), 0.05, None)
                assert distance > -1e-4, f"{name}: content geom {g} penetrates geom {h} by {-distance:.4f} m"


def test_jitter_is_seeded():
    scene = load_scene("mug_inclined")
    nominal = place_scene(scene, None)
    a = place_scene(scene, np.random.default_rng(7))
    b = place_scene(scene, np.random.default_rng(7))
    c = place_scene(scene, np.random.default_rng(8))
    poses = lambda p: np.stack([o.T_base_obj for o in p.objects])  # noqa: E731
    assert np.array_equal(poses(a), poses(b))
    assert not np.allclose(poses(a), poses(c))
    shift = np.linalg.norm(poses(a)[:, :2, 3] - poses(nominal)[:, :2, 3], axis=1)
    assert 0 < shift.max() <= scene.jitter.pos_m + 0.1 * 2 * np.sin(np.deg2rad(scene.jitter.yaw_deg) / 2) + 1e-9
    # the ball moves with its mug: same relative pose
    rel = lambda p: np.linalg.inv(p.by_name("mug").T_base_obj) @ p.by_name("ball").T_base_obj  # noqa: E731
    assert np.allclose(rel(a), rel(nominal), atol=1e-9)
    # and the goal view's position with them; its orientation is the file's, not yawed (a yawed
    # view is one no action can take: see tests/world/sim/test_placement.py)
    goal_in_mug = lambda p: (np.linalg.inv(p.by_name("mug").T_base_obj) @ p.T_base_goal[:, 3])[:3]  # noqa: E731
    assert np.allclose(goal_in_mug(a), goal_in_mug(nominal), atol=1e-9)
    assert np.allclose(a.T_base_goal[:3, :3], nominal.T_base_goal[:3, :3], atol=1e-12)


def test_answers_match_after_normalisation():
    scene = load_scene("mug_inclined")
    assert scene.accepts("A white Golf-Ball.")
    assert scene.accepts("There is a ball inside the mug")
    assert not scene.accepts("It is not a ball")
    assert not scene.accepts("a strawberry")
    assert not scene.accepts("")
    assert not scene.accepts("football")  # whole words only
