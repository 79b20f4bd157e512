"""The information-gain next-best-view baseline on scenes with a wall hiding one side of the target."""

import dataclasses
import json

import numpy as np
import pytest

from apvlm.core.errors import ConfigError
from apvlm.core.scene import load_scene
from apvlm.episode.loop import AgentConfig
from apvlm.methods.nbv import NBVConfig, NextBestView, region_of_interest, run_nbv
from apvlm.methods.registry import method
from apvlm.methods.voxels import FREE, OCCUPIED, UNKNOWN
from apvlm.records.episode import RunIdentity, write_episode
from apvlm.world.sim.world import SimWorld

BALL_XY = (0.05, 0.45)

WALL_SCENE = """
name = "ball_wall_{side}"
query = "What is lying by the wall?"
answers = ["golf ball", "ball"]

[[objects]]
name = "ball"
kind = "ball"
pos = [{bx}, {by}, 0.0]
size = {{ radius = 0.0214 }}
rgba = [0.95, 0.95, 0.95, 1.0]
target = true

[[objects]]
name = "wall"
kind = "box"
pos = [{bx}, {wy}, 0.0]
size = {{ x = 0.24, y = 0.02, z = 0.25 }}
rgba = [0.2, 0.3, 0.7, 1.0]

[jitter]
pos_m = 0.0
yaw_deg = 0.0
"""


def _wall_world(tmp_path_factory, side: str) -> SimWorld:
    wall_y = BALL_XY[1] + (0.05 if side == "far" else -0.05)
    path = tmp_path_factory.mktemp(side) / "scene.toml"
    path.write_text(WALL_SCENE.format(side=side, bx=BALL_XY[0], by=BALL_XY[1], wy=wall_y))
    return SimWorld(load_scene(path), "panda")


@pytest.fixture(scope="module")
def far_wall(tmp_path_factory):
    """The wall behind the ball (seen from the robot): the open side faces the robot."""
    with _wall_world(tmp_path_factory, "far") as w:
        yield w


@pytest.fixture(scope="module")
def near_wall(tmp_path_factory):
    """The wall between the robot and the ball: the open side faces away from it."""
    with _wall_world(tmp_path_factory, "near") as w:
        yield w


@pytest.mark.slow
def test_one_depth_image_frees_the_visible_table_and_marks_the_wall(far_wall):
    far_wall.go_home()
    planner = NextBestView(far_wall, far_wall)
    obs = far_wall.observe(depth=True)
    planner.integrate(obs.depth, obs.T_base_cam)
    vs = planner.map.voxel_size
    # table cells (the lowest layer) in the home view, away from the ball and the wall
    table = np.array([[x, y, 0.5 * vs] for x in (-0.2, -0.1, 0.0, 0.15) for y in (0.2, 0.3, 0.38)])
    assert far_wall.bounds.contains(obs.T_base_cam[:3, 3]) and np.all(planner.map.state_at(table) == FREE)
    wall_y = BALL_XY[1] + 0.05
    # the wall's top layer of cells (its top face is at 0.25 m, a cell boundary: the cells above are free)
    wall_top = np.array([[x, wall_y, 0.25 - 0.25 * vs] for x in (0.0, 0.05, 0.1)])
    assert np.all(planner.map.state_at(wall_top) == OCCUPIED)
    ball_top = np.array([[BALL_XY[0], BALL_XY[1], 2 * 0.0214 - 0.25 * vs]])
    assert planner.map.state_at(ball_top)[0] == OCCUPIED
    under_ball = np.array([[BALL_XY[0], BALL_XY[1], 0.5 * vs]])
    behind_wall = np.array([[0.05, wall_y + 0.05, 0.5 * vs]])  # in the wall's shadow
    assert planner.map.state_at(under_ball)[0] == UNKNOWN and planner.map.state_at(behind_wall)[0] == UNKNOWN


def _first_view(world):
    world.go_home()
    episode = run_nbv(
        world,
        method("NBV").ground_truth_client("oracle", world, world),
        NBVConfig(),
        query=world.scene.query,
        truth=world,
    )
    moved = [s for s in episode.steps if s.action is not None]
    assert moved, [s.attempts for s in episode.steps]
    return episode, moved[0]


@pytest.mark.slow
@pytest.mark.parametrize("side", ["far", "near"])
def test_the_planner_looks_from_the_open_side(side, far_wall, near_wall):
    world = far_wall if side == "far" else near_wall
    wall_y = BALL_XY[1] + (0.05 if side == "far" else -0.05)
    episode, step = _first_view(world)
    T = step.action.camera_pose()
    camera_y = T[:3, 3][1]
    # the camera is on the ball's side of the wall, and the ball is in full view from there
    assert (camera_y - wall_y) * (BALL_XY[1] - wall_y) > 0
    assert world.target_identifiable(T)
    assert episode.success and episode.termination == "answered"
    # every candidate behind the wall would have revealed less than the chosen one
    planner = NextBestView(world, world)
    home = episode.steps[0].observation
    planner.integrate(home.depth, home.T_base_cam)
    gains = planner.gains()
    behind = (planner.poses[:, 1, 3] - wall_y) * (BALL_XY[1] - wall_y) < 0
    chosen = int(step.attempts[-1].split("gain ")[1].split(" ")[0])  # "(x; y; z): gain N cells ...: moved"
    assert gains[behind].max() < chosen


@pytest.mark.slow
def test_episode_is_recorded_like_ap_vlm(far_wall, tmp_path):
    far_wall.go_home()
    nbv = method("NBV")
    episode = nbv.run(
        far_wall,
        nbv.ground_truth_client("oracle", far_wall, far_wall),
        AgentConfig(),
        query=far_wall.scene.query,
        truth=far_wall,
    )
    assert episode.method == "NBV"
    expected = {
        "tlp",
        "pe",
        "oe_deg",
        "oracle_hit",
        "pe_goal",
        "oe_deg_goal",
        "oracle_hit_goal",
        "iterations",
        "moves",
        "vlm_calls",
        "tokens_in",
        "tokens_out",
        "cost_usd",
        "unpriced_calls",
        "implausible_usage_calls",
        "cache_hits",
        "cache_write_errors",
        "duration_s",
        "approach_length",
        "reasks",
        "policy_reasks",
        "reply_reasks",
    }
    assert set(episode.metrics) == expected
    assert episode.metrics["tlp"] > 0 and episode.metrics["moves"] >= 1
    assert episode.metrics["vlm_calls"] == len(episode.steps)  # one analyzer call per view
    assert all(c.prompt_name == "analyzer" for s in episode.steps for c in s.calls)
    record = json.loads(
        write_episode(episode, tmp_path / "ep", run=RunIdentity(scene="ball_wall_far")).model_dump_json()
    )
    assert record["action_space"] == "NBV" and record["success"] is True
    assert record["steps"][0]["action"]["description"] == episode.steps[0].action.describe()


@pytest.mark.slow
def test_it_spends_the_iteration_budget_as_ap_vlm_does(far_wall):
    oracle = method("NBV").ground_truth_client("oracle", far_wall, far_wall)
    steps = {}
    for budget in ("moves", "verdicts"):
        far_wall.go_home()
        config = NBVConfig(max_iterations=1, budget=budget, confidence_threshold=1.1)  # never answers
        episode = run_nbv(far_wall, oracle, config, query=far_wall.scene.query, truth=far_wall)
        assert episode.termination == "max_iterations" and episode.config.budget == budget
        steps[budget] = (len(episode.steps), episode.metrics["moves"])
    assert steps == {"moves": (2, 1), "verdicts": (1, 0)}


@pytest.mark.slow
def test_it_stops_when_no_view_gains_enough(far_wall):
    far_wall.go_home()
    oracle = method("NBV").ground_truth_client("oracle", far_wall, far_wall)
    episode = run_nbv(far_wall, oracle, NBVConfig(min_gain_fraction=1.0), query=far_wall.scene.query, truth=far_wall)
    assert episode.termination == "no_gain" and len(episode.steps) == 1
    assert episode.metrics["tlp"] == 0.0 and np.allclose(far_wall.T_base_cam, far_wall.T_base_home, atol=1e-3)


def test_region_is_the_host_container(world_factory):
    world = world_factory("mug_inclined")
    roi = region_of_interest(world, margin=0.0)
    mug = world.placement.by_name("mug")
    rim_centre = (mug.T_base_obj @ np.array([0.0, 0.0, mug.shape.opening_height, 1.0]))[:3]
    ball = world.placement.by_name("ball").T_base_obj[:3, 3]
    for p in (rim_centre, ball, mug.T_base_obj[:3, 3]):
        assert np.all(p >= np.asarray(roi.lo) - 1e-9) and np.all(p <= np.asarray(roi.hi) + 1e-9)
    assert roi.lo[2] >= 0.0


class _WithoutDepth:
    """A world whose camera gives colour only, as an RGB camera on a real arm would."""

    def __init__(self, world):
        self._world = world

    def __getattr__(self, name):
        return getattr(self._world, name)

    def observe(self, *, depth=False):
        return dataclasses.replace(self._world.observe(depth=depth), depth=None)


def test_a_world_without_depth_and_a_space_without_views_are_config_errors(far_wall):
    far_wall.go_home()
    oracle = method("NBV").ground_truth_client("oracle", far_wall, far_wall)
    with pytest.raises(ConfigError, match="NBV fuses depth images"):
        run_nbv(_WithoutDepth(far_wall), oracle, NBVConfig(), query=far_wall.scene.query, truth=far_wall)
    with pytest.raises(ConfigError, match="NAP has none"):
        NextBestView(far_wall, far_wall, NBVConfig(action_space="NAP"))
