"""SimWorld is a World and a GroundTruth; the agent and the methods see only those protocols."""

import re
from pathlib import Path

import numpy as np
import pytest

import apvlm
from apvlm.core.errors import ConfigError
from apvlm.world import GroundTruth, PlanCheck, World

SRC = Path(apvlm.__file__).parent


def _members(protocol: type) -> set[str]:
    names = set(getattr(protocol, "__annotations__", {}))
    names |= {
        n for n, v in vars(protocol).items() if not n.startswith("_") and (callable(v) or isinstance(v, property))
    }
    return names


@pytest.mark.parametrize("protocol", [World, GroundTruth])
def test_simworld_has_every_member_of_the_protocols(world_factory, protocol):
    world = world_factory("golfball_mug")
    members = _members(protocol)
    assert len(members) >= 8, members
    missing = sorted(m for m in members if not hasattr(world, m))
    assert not missing, f"SimWorld lacks {missing} of {protocol.__name__}"
    for name in members:
        if callable(getattr(protocol, name, None)) and not isinstance(vars(protocol).get(name), property):
            assert callable(getattr(world, name)), name


def test_check_camera_agrees_with_move_camera_and_does_not_move(world_factory):
    world = world_factory("tin_upright")
    world.go_home()
    here = world.T_base_cam
    reachable = world.T_base_home.copy()
    reachable[:3, 3] += [0.05, 0.05, -0.2]
    outside = world.T_base_home.copy()
    outside[:3, 3] = [2.0, 0.3, 0.5]
    ok, refused = world.check_camera(reachable), world.check_camera(outside)
    assert np.array_equal(world.T_base_cam, here)
    assert ok == PlanCheck(True, None)
    assert not refused.ok and refused.reason.startswith("outside workspace")
    assert world.move_camera(outside).reason == refused.reason
    assert world.move_camera(reachable).ok
    world.go_home()


@pytest.mark.slow
def test_look_ahead_estimate_and_object_poses(world_factory):
    world = world_factory("golfball_mug", seed=2)
    goal = world.T_base_goal
    full = world.target_pixels(goal)
    quarter = world.target_pixels(goal, downscale=4)
    assert full >= world.answerable_pixels
    assert abs(quarter - full) <= 0.15 * full, (quarter, full)
    assert world.target_pixels(goal, downscale=1) == full
    with pytest.raises(ConfigError, match="downscale"):
        world.target_pixels(goal, downscale=0)
    names = [o.name for o in world.objects()]
    assert names == [o.name for o in world.scene.objects]
    ball = world.object_pose("ball")
    placed = world.placement.by_name("ball")
    assert ball.inside == placed.spec.inside and np.array_equal(ball.T_base_obj, placed.T_base_obj)
    assert np.allclose(ball.centre_base, placed.T_base_obj[:3, 3] + placed.shape.half_height * placed.T_base_obj[:3, 2])


def test_nothing_above_world_names_the_simulator_but_the_place_that_builds_it():
    """Outside world/, only app/worlds.py may know SimWorld, and no code reaches into a simulated
    world's internals (its MuJoCo model and data, its renderer or planner)."""
    files = [p for p in sorted(SRC.rglob("*.py")) if "world" not in p.relative_to(SRC).parts[:1]]
    assert SRC / "app" / "worlds.py" in files and SRC / "viewer" / "video.py" in files
    for path in files:
        text = path.read_text()
        if path != SRC / "app" / "worlds.py":
            assert not re.search(r"SimWorld|apvlm\.world\.sim", text), path.relative_to(SRC)
        if path != SRC / "app" / "bench.py":  # the simulator's own stage timings
            assert not re.search(r"\b(world|truth)\.(built|model|data|renderer|planner)\b", text), path.relative_to(SRC)
