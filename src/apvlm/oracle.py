"""Ground-truth policies for the simulator: the oracle (an upper bound) and random (a lower bound).

Neither is a VLM and neither is ever named like one: they read the simulator's state.

- The **oracle analyzer** answers exactly when the target is identifiable from the current view
  (its visible pixels pass the world's threshold), and then answers correctly.
- The **oracle policy** scores every candidate action of the space (:func:`candidate_actions`)
  by the target's visible pixels in a cheap low-resolution segmentation render from the
  candidate's camera pose, saturated at the identifiability threshold (any view that suffices is
  as good as any other), and takes the best reachable one, ties broken by the camera's straight
  distance from where it is, then by fewer rotations. Places already visited are skipped.
- The **random policy** takes a uniformly random candidate that is reachable and not yet visited.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apvlm.actions import Action, ActionSpace, candidate_actions
from apvlm.camera import project_points
from apvlm.grid import Grid
from apvlm.knowledge import Knowledge
from apvlm.world.sim.render import SceneRenderer
from apvlm.world.sim.world import SimWorld

__all__ = ["OracleAnalyzer", "OraclePolicy", "RandomPolicy", "Choice"]

_LOOKAHEAD_SCALE = 4  # look-ahead renders at 1/4 of the camera's width and height
_MAX_PLAN_CHECKS = 25


@dataclass(frozen=True)
class Choice:
    """An action chosen from ground truth, with why."""

    action: Action | None
    reasoning: str
    expected_pixels: int | None = None


class OracleAnalyzer:
    """Answers from ground truth: identifiable or not, and then the scene's first accepted answer."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def analyze(self) -> tuple[bool, str, float, str]:
        """(answerable, answer, confidence, reasoning) for the current wrist-camera view."""
        pixels = self.world.target_pixels()
        need = self.world.answerable_pixels
        if pixels >= need:
            return True, self.world.scene.answers[0], 1.0, f"target covers {pixels} px (>= {need})"
        return False, "", 0.0, f"target covers {pixels} px (< {need})"


class _Lookahead:
    """Low-resolution segmentation renders from candidate poses."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        width = max(16, world.intrinsics.width // _LOOKAHEAD_SCALE)
        height = max(16, world.intrinsics.height // _LOOKAHEAD_SCALE)
        self.renderer = SceneRenderer(world.model, width=width, height=height)
        self.scale = (world.intrinsics.width * world.intrinsics.height) / (width * height)
        self.target_body = world.built.object_bodies[world.scene.target.name]
        target = world.placement.by_name(world.scene.target.name)
        self.target_centre = (target.T_base_obj @ np.array([0.0, 0.0, target.shape.half_height, 1.0]))[:3]

    def pixels(self, T_base_cam: np.ndarray) -> int:
        """Estimated full-resolution target pixels from ``T_base_cam``."""
        _, _, in_image = project_points(self.target_centre[None], T_base_cam, self.world.intrinsics)
        if not in_image[0]:  # skip the render: the target is out of view
            return 0
        bodies = self.renderer.body_ids(self.world.data, T_base_cam)
        return int(round(np.count_nonzero(bodies == self.target_body) * self.scale))

    def close(self) -> None:
        self.renderer.close()


def _unvisited(candidates: list[Action], knowledge: Knowledge) -> list[Action]:
    return [a for a in candidates if knowledge.revisits(a) is None]


class OraclePolicy:
    """The best next view by ground-truth visibility (see the module docs)."""

    def __init__(self, world: SimWorld, space: ActionSpace, grid: Grid) -> None:
        self.world = world
        self.space = space
        self.candidates = candidate_actions(space, grid)
        self._lookahead = _Lookahead(world)

    def close(self) -> None:
        self._lookahead.close()

    def choose(self, knowledge: Knowledge) -> Choice:
        need = self.world.answerable_pixels
        here = self.world.T_base_cam[:3, 3]
        scored = []
        for action in _unvisited(self.candidates, knowledge):
            pixels = self._lookahead.pixels(action.camera_pose())
            distance = float(np.linalg.norm(np.asarray(action.position_base) - here))
            turns = (action.rot_x_deg != 0) + (action.rot_y_deg != 0)
            scored.append((-min(pixels, need), round(distance, 6), turns, pixels, action))
        scored.sort(key=lambda s: s[:3])  # the view that suffices, nearest, with the fewest rotations
        for *_, pixels, action in scored[:_MAX_PLAN_CHECKS]:
            if self.world.plan_camera(action.camera_pose()).ok:
                verdict = "identifiable" if pixels >= need else "the best view available"
                return Choice(action, f"oracle: {action.describe()} shows the target over ~{pixels} px ({verdict})",
                              pixels)
        return Choice(None, "oracle: no reachable unvisited candidate")


class RandomPolicy:
    """A uniformly random reachable, unvisited candidate."""

    def __init__(self, world: SimWorld, space: ActionSpace, grid: Grid, rng: np.random.Generator) -> None:
        self.world = world
        self.candidates = candidate_actions(space, grid)
        self.rng = rng

    def close(self) -> None:
        pass

    def choose(self, knowledge: Knowledge) -> Choice:
        pool = _unvisited(self.candidates, knowledge)
        order = self.rng.permutation(len(pool))
        for k in order[:_MAX_PLAN_CHECKS]:
            action = pool[int(k)]
            if self.world.plan_camera(action.camera_pose()).ok:
                return Choice(action, f"random: {action.describe()}")
        return Choice(None, "random: no reachable unvisited candidate found")
