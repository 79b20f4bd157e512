"""The oracle policy's choice is its full ranking's, made with fewer look-ahead renders."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.episode.actions import ACTION_SPACES, make_grid
from apvlm.episode.knowledge import Knowledge, Visit
from apvlm.methods.ground_truth import _MAX_PLAN_CHECKS, OraclePolicy


def _full_ranking(policy: OraclePolicy, knowledge: Knowledge, need: int):
    """The choice as the module docs state it: every unvisited candidate scored, ranked by
    (-min(pixels, need), distance, rotations), the first reachable of the first few checks."""
    here = policy.world.T_base_cam[:3, 3]
    scored = []
    for action in policy.candidates:
        if knowledge.revisits(action) is not None:
            continue
        pixels = policy._lookahead(action.camera_pose())
        distance = round(float(np.linalg.norm(np.asarray(action.position_base) - here)), 6)
        turns = (action.rot_x_deg != 0) + (action.rot_y_deg != 0)
        scored.append((-min(pixels, need), distance, turns, pixels, action))
    scored.sort(key=lambda s: s[:3])
    for *_, pixels, action in scored[:_MAX_PLAN_CHECKS]:
        if policy.world.check_camera(action.camera_pose()).ok:
            return action, pixels
    return None, None


class _Counting:
    """The world as the policy sees it, counting its look-ahead renders; ``need`` overrides the threshold."""

    def __init__(self, world, need: int | None = None) -> None:
        self._world, self.renders = world, 0
        self.answerable_pixels = world.answerable_pixels if need is None else need

    def target_pixels(self, *args, **kwargs) -> int:
        self.renders += 1
        return self._world.target_pixels(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._world, name)


@pytest.mark.slow
@pytest.mark.parametrize("space", ["3Dx", "2DA"])
@pytest.mark.parametrize("raise_need", [False, True], ids=["a-view-suffices", "none-suffices"])
def test_the_oracle_takes_the_action_its_full_ranking_takes(world_factory, space, raise_need):
    world = world_factory("mug_inclined", "panda", 0)
    counting = _Counting(world, need=10**7 if raise_need else None)  # 10^7 px: no view suffices
    grid = make_grid(ACTION_SPACES[space], world.markers.reference.T_base_marker)
    policy = OraclePolicy(world, counting, ACTION_SPACES[space], grid)
    knowledge = Knowledge()
    for step in range(2):  # from home, then with the first choice visited
        choice = policy.choose(knowledge)
        renders = counting.renders
        action, pixels = _full_ranking(policy, knowledge, counting.answerable_pixels)
        assert choice.action == action and choice.expected_pixels == pixels
        full = counting.renders - renders
        if raise_need:
            assert renders == full  # no shortcut: every candidate in view looked at
        elif space == "3Dx" and step == 0:  # it stops at the first reachable view that suffices, of many
            assert 0 < renders < full / 2
        else:
            assert renders <= full
        counting.renders = 0
        a = choice.action
        knowledge.add(Visit(len(knowledge.visits), "moved", a.position_base, a.rot_x_deg, a.rot_y_deg))
