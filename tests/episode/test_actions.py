import numpy as np
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import look_down_rotation, rotation_angle
from apvlm.episode.actions import (
    ACTION_SPACES,
    ActionError,
    action_from_reply,
    action_space,
    candidate_actions,
    lowest_level,
    make_grid,
)
from apvlm.episode.knowledge import Knowledge, Visit
from apvlm.perception.grid import grid_spec
from apvlm.perception.marker_layout import default_layout

ANCHOR = default_layout().reference.T_base_marker


def test_the_eight_spaces_of_the_paper():
    assert list(ACTION_SPACES) == ["NAP", "2DNA", "2DA", "3DD", "3DC", "3Dx", "3DxN", "3Dxy"]
    assert not action_space("NAP").moves and make_grid(action_space("NAP"), ANCHOR) is None
    assert not action_space("2DNA").labels and action_space("2DA").labels
    assert not action_space("3DxN").home_image and action_space("3Dx").home_image
    with pytest.raises(ConfigError, match="3Dxy"):
        action_space("4D")


def test_each_space_draws_the_papers_2d_or_3d_grid():
    # The action space chooses the grid; the grid module knows only 2D and 3D geometry.
    assert (
        make_grid(action_space("2DNA"), ANCHOR).spec == make_grid(action_space("2DA"), ANCHOR).spec == grid_spec("2D")
    )
    for name in ("3DD", "3DC", "3Dx", "3DxN", "3Dxy"):
        assert make_grid(action_space(name), ANCHOR).spec == grid_spec("3D")


@pytest.mark.parametrize("name", list(ACTION_SPACES))
def test_each_space_yields_only_poses_it_allows(name):
    space = action_space(name)
    grid = make_grid(space, ANCHOR)
    actions = candidate_actions(space, grid) if grid else []
    if not space.moves:
        assert actions == []
        return
    lo, hi = grid.bounds_base()
    for a in actions:
        T = a.camera_pose()
        assert np.allclose(T[:3, 3], a.position_base)
        assert T[2, 3] >= space.min_camera_height
        if space.grid == "3D":
            assert np.all(T[:3, 3] >= lo - 1e-9) and np.all(T[:3, 3] <= hi + 1e-9)
        else:
            assert np.isclose(T[2, 3], space.plane_camera_height)
        if space.target == "vertex":
            assert any(np.allclose(T[:2, 3], v.position_base[:2]) for v in grid.vertices)
        assert a.rot_x_deg in ((-35, 0, 35) if "x" in space.rotations else (0,))
        assert a.rot_y_deg in ((-35, 0, 35) if "y" in space.rotations else (0,))
        expected = look_down_rotation(rot_x_rad=np.deg2rad(a.rot_x_deg), rot_y_rad=np.deg2rad(a.rot_y_deg))
        assert rotation_angle(T[:3, :3], expected) < 1e-9
    rotations = {(a.rot_x_deg, a.rot_y_deg) for a in actions}
    assert len(rotations) == {0: 1, 1: 3, 2: 9}[len(space.rotations)]


def test_replies_outside_the_space_are_refused_with_a_reason():
    s3dd, s3dx, s2da = action_space("3DD"), action_space("3Dx"), action_space("2DA")
    g3, g2 = make_grid(s3dd, ANCHOR), make_grid(s2da, ANCHOR)
    with pytest.raises(ActionError, match="on the table"):
        action_from_reply(s3dd, g3, vertex="(1; 1; 0)")
    with pytest.raises(ActionError, match="outside the grid"):
        action_from_reply(s3dd, g3, vertex="(7; 1; 2)")
    with pytest.raises(ActionError, match="names no level"):
        action_from_reply(s3dd, g3, vertex="(1; 1)")
    with pytest.raises(ActionError, match="outside the cube"):
        action_from_reply(s3dx, g3, point=(1.0, 3.5, 2.0))
    with pytest.raises(ActionError, match="rotation about y is not allowed"):
        action_from_reply(s3dx, g3, point=(1.0, 1.0, 2.0), rot_y_deg=35)
    with pytest.raises(ActionError, match="-35, 0 or 35"):
        action_from_reply(s3dx, g3, point=(1.0, 1.0, 2.0), rot_x_deg=20)
    with pytest.raises(ActionError, match="finite"):
        action_from_reply(s3dx, g3, point=(1.0, float("nan"), 2.0))
    a = action_from_reply(s2da, g2, vertex="(2; 1)")
    assert np.allclose(a.position_base, [0.1, 0.3, 0.3]) and a.describe() == "(2; 1)"
    b = action_from_reply(s3dx, g3, point=(1.5, 2.0, 2.5), rot_x_deg=-35)
    assert np.allclose(b.position_base, [0.0, 0.5, 0.25]) and b.describe() == "(1.5; 2; 2.5) rot x -35"


def test_knowledge_flags_revisits_and_renders_history():
    space, grid = action_space("3Dx"), make_grid(action_space("3Dx"), ANCHOR)
    a = action_from_reply(space, grid, point=(1.0, 2.0, 3.0), rot_x_deg=35)
    k = Knowledge()
    k.add(Visit(0, "home", (-0.1, 0.3, 0.8), answerable=False, reasoning="mug faces away"))
    assert k.revisits(a) is None
    k.add(Visit(1, a.describe(), a.position_base, a.rot_x_deg, 0, False, "", 0.2, "rim in view"))
    assert k.revisits(a) is not None
    other = action_from_reply(space, grid, point=(1.0, 2.0, 3.0))
    assert k.revisits(other) is None  # same place, other orientation
    text = k.render()
    assert "step 0, at home" in text and "(1; 2; 3) rot x +35" in text and "rotated x +35" in text
    assert k.visited_positions().shape == (2, 3)


@pytest.mark.parametrize("min_height", [0.05, 0.15, 0.0])
def test_the_schema_the_text_and_the_check_agree_on_the_lowest_level(min_height):
    import dataclasses
    import json

    from apvlm.episode.loop import reply_models
    from apvlm.episode.wording import describe_action_space
    from apvlm.vlm import parse_reply

    space = dataclasses.replace(action_space("3DC"), min_camera_height=min_height)
    grid = make_grid(space, ANCHOR)
    z_min = {0.05: 0.5, 0.15: 1.5, 0.0: 0.0}[min_height]  # levels 0.1 m apart from the table up
    assert lowest_level(space, grid) == pytest.approx(z_min)
    assert f"points below z = {z_min:g} are on the table" in describe_action_space(space, grid)
    policy, _ = reply_models(space, grid)
    assert f"z in [{z_min:g}, 3]" in json.dumps(policy.model_json_schema())
    assert action_from_reply(space, grid, point=(1.0, 1.0, z_min)).position_base[2] == pytest.approx(min_height)
    assert parse_reply(json.dumps({"reasoning": "", "point": [1, 1, z_min]}), policy).ok
    if z_min > 0:
        below = z_min - 0.1
        assert not parse_reply(json.dumps({"reasoning": "", "point": [1, 1, below]}), policy).ok
        with pytest.raises(ActionError, match=f"z at least {z_min:g}"):
            action_from_reply(space, grid, point=(1.0, 1.0, below))


def test_candidates_are_made_once_per_grid_and_follow_its_anchor():
    space = action_space("3Dx")
    first = candidate_actions(space, make_grid(space, ANCHOR))
    first.clear()  # the caller's list is its own
    again = candidate_actions(space, make_grid(space, ANCHOR))
    assert again and again[0] is candidate_actions(space, make_grid(space, ANCHOR))[0]  # kept, not remade
    moved = ANCHOR.copy()
    moved[0, 3] += 0.1
    shifted = candidate_actions(space, make_grid(space, moved))
    assert len(shifted) == len(again)
    assert np.allclose(np.subtract([a.position_base for a in shifted], [a.position_base for a in again]), [0.1, 0, 0])
