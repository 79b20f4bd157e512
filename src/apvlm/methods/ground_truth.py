"""Ground-truth policies for the simulator: the oracle (an upper bound) and random (a lower bound).

Neither is a VLM and neither is ever named like one: they read the simulator's ground truth
(:class:`~apvlm.world.ground_truth.GroundTruth`) and check motions on the
:class:`~apvlm.world.World` without moving.

- The **oracle analyzer** answers exactly when the target is identifiable from the current view
  (its visible pixels pass the world's threshold; for a count query, its group's,
  :meth:`~apvlm.world.ground_truth.GroundTruth.target_pixels`), and then answers the scene's
  first accepted answer, which the scene's grader accepts.
- The **oracle policy** scores every candidate action of the space (:func:`candidate_actions`)
  by the target's visible pixels in a cheap low-resolution segmentation render from the
  candidate's camera pose, saturated at the identifiability threshold (any view that suffices is
  as good as any other), and takes the best reachable one, ties broken by the camera's straight
  distance from where it is, then by fewer rotations. Places already visited are skipped.
- The **random policy** takes a uniformly random candidate that is reachable and not yet visited.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import as_xyz
from apvlm.episode.actions import Action, ActionSpace, candidate_actions
from apvlm.episode.knowledge import Knowledge, Visit
from apvlm.perception.camera import project_points
from apvlm.perception.grid import Grid
from apvlm.vlm import VLMClient
from apvlm.vlm.call_record import Outcome
from apvlm.vlm.conversation import Conversation, RawReply
from apvlm.vlm.retry import Failure
from apvlm.vlm.usage import Price, PriceTable
from apvlm.world.ground_truth import GroundTruth
from apvlm.world.protocol import World

__all__ = [
    "OracleAnalyzer",
    "OraclePolicy",
    "RandomPolicy",
    "Choice",
    "GroundTruthBackend",
    "GroundTruthTransport",
]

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

    def __init__(self, truth: GroundTruth) -> None:
        self.truth = truth

    def analyze(self) -> tuple[bool, str, float, str]:
        """(answerable, answer, confidence, reasoning) for the current wrist-camera view."""
        pixels = self.truth.target_pixels()
        need = self.truth.answerable_pixels
        if pixels >= need:
            return True, self.truth.scene.answers[0], 1.0, f"target covers {pixels} px (>= {need})"
        return False, "", 0.0, f"target covers {pixels} px (< {need})"


def _unvisited(candidates: list[Action], knowledge: Knowledge) -> list[Action]:
    return [a for a in candidates if knowledge.revisits(a) is None]


class OraclePolicy:
    """The best next view by ground-truth visibility (see the module docs)."""

    def __init__(self, world: World, truth: GroundTruth, space: ActionSpace, grid: Grid) -> None:
        self.world = world
        self.truth = truth
        self.space = space
        self.candidates = candidate_actions(space, grid)
        self._group_centres = np.array([truth.object_pose(n).centre_base for n in truth.scene.target_group])

    def _lookahead(self, T_base_cam: np.ndarray) -> int:
        """Estimated full-resolution target (group) pixels from ``T_base_cam``, from a low-resolution render."""
        _, _, in_image = project_points(self._group_centres, T_base_cam, self.world.intrinsics)
        if not in_image.all():  # skip the render: the target, or a member of its group, is out of view
            return 0
        return self.truth.target_pixels(T_base_cam, downscale=_LOOKAHEAD_SCALE)

    def choose(self, knowledge: Knowledge) -> Choice:
        """The best reachable unvisited candidate (see the module docs), or none.

        The candidates are ranked by ``(-min(pixels, need), distance, rotations)`` and the first
        :data:`_MAX_PLAN_CHECKS` of that ranking are plan-checked in order. A view that suffices
        outranks every other, so they are looked at nearest first, and the first of them that
        is reachable is the answer without rendering the rest: the ranking of the others matters
        only when no view that suffices is reachable among the checks allowed.
        """
        need = self.truth.answerable_pixels
        here = self.world.T_base_cam[:3, 3]
        ranked = []
        for action in _unvisited(self.candidates, knowledge):
            distance = float(np.linalg.norm(np.asarray(action.position_base) - here))
            turns = (action.rot_x_deg != 0) + (action.rot_y_deg != 0)
            ranked.append((round(distance, 6), turns, action))
        ranked.sort(key=lambda r: r[:2])  # stable: ties keep the candidates' order, as the full ranking does
        looked: list[tuple[int, Action]] = []  # (pixels, action), nearest first
        checks = 0
        for *_, action in ranked:  # the views that suffice, nearest first
            pixels = self._lookahead(action.camera_pose())
            looked.append((pixels, action))
            if pixels >= need:
                if self.world.check_camera(action.camera_pose()).ok:
                    return self._choice(action, pixels)
                checks += 1
                if checks == _MAX_PLAN_CHECKS:
                    return Choice(None, "oracle: no reachable unvisited candidate")
        # no view that suffices is reachable: the best of the rest, by their pixels
        rest = sorted((r for r in looked if r[0] < need), key=lambda r: -r[0])  # stable: nearest first among equals
        for pixels, action in rest[: _MAX_PLAN_CHECKS - checks]:
            if self.world.check_camera(action.camera_pose()).ok:
                return self._choice(action, pixels)
        return Choice(None, "oracle: no reachable unvisited candidate")

    def _choice(self, action: Action, pixels: int) -> Choice:
        verdict = "identifiable" if pixels >= self.truth.answerable_pixels else "the best view available"
        return Choice(action, f"oracle: {action.describe()} shows the target over ~{pixels} px ({verdict})", pixels)


class RandomPolicy:
    """A uniformly random reachable, unvisited candidate."""

    def __init__(self, world: World, space: ActionSpace, grid: Grid, rng: np.random.Generator) -> None:
        self.world = world
        self.candidates = candidate_actions(space, grid)
        self.rng = rng

    def choose(self, knowledge: Knowledge) -> Choice:
        pool = _unvisited(self.candidates, knowledge)
        order = self.rng.permutation(len(pool))
        for k in order[:_MAX_PLAN_CHECKS]:
            action = pool[int(k)]
            if self.world.check_camera(action.camera_pose()).ok:
                return Choice(action, f"random: {action.describe()}")
        return Choice(None, "random: no reachable unvisited candidate found")


class GroundTruthBackend(ABC):
    """What every backend answered from the simulator shares (the ``oracle`` and ``random`` specs).

    A :class:`~apvlm.vlm.conversation.Transport` once a subclass implements ``send``. There is
    no key, nothing to retry and nothing to pay: the client built by :meth:`client` prices the
    backend's calls at zero.

    Args:
        kind: ``oracle`` or ``random``.
        truth: The trial's ground truth the replies come from.
    """

    secrets: tuple[str, ...] = ()
    retries = False

    def __init__(self, kind: str, truth: GroundTruth) -> None:
        if kind not in ("oracle", "random"):
            raise ConfigError(f"ground-truth backends are 'oracle' and 'random', not {kind!r}")
        self.backend = kind
        self.model = "ground-truth" if kind == "oracle" else "uniform"
        self.truth = truth

    @abstractmethod
    def send(
        self, conversation: Conversation, *, schema: dict, schema_name: str, params: dict, timeout_s: float
    ) -> RawReply:
        """The reply to one request, answered from ground truth (the transport's ``send``)."""

    def client(self) -> VLMClient:
        """A :class:`~apvlm.vlm.VLMClient` for this backend, at zero cost."""
        return VLMClient(self, prices=PriceTable({self.model: Price(0.0, 0.0)}, as_read_on="not applicable: no API"))

    def close(self) -> None:
        return None

    def preflight(self, *, timeout_s: float) -> None:
        return None

    def classify(self, exc: Exception) -> Failure:
        return Failure(outcome=Outcome.INTERNAL_ERROR, message=f"{type(exc).__name__}: {exc}", retryable=False)


class GroundTruthTransport(GroundTruthBackend):
    """A VLM backend answered from the simulator's state: the ``oracle`` and ``random`` specs.

    It speaks the same reply schemas as a real model, so its calls go through the same client,
    records, replay and validation. The analyzer verdict is always the oracle's; the policy is
    the oracle's or, for ``random``, a random candidate. The images and prompt text it is sent
    are ignored (they are still hashed and recorded like any other call).

    Args:
        kind: ``oracle`` or ``random``.
        world: The world the episode drives (where the camera is; motions are checked, never made).
        truth: Its ground truth (target visibility, look-ahead renders, the accepted answers).
        space: The episode's action space.
        grid: Its grid (None for NAP).
        rng: The random policy's choices.
    """

    def __init__(
        self,
        kind: str,
        world: World,
        truth: GroundTruth,
        *,
        space: ActionSpace,
        grid: Grid | None,
        rng: np.random.Generator | None = None,
    ) -> None:
        super().__init__(kind, truth)
        self.world = world
        self.space = space
        self.analyzer = OracleAnalyzer(truth)
        self._seen = Knowledge()
        self._grid = grid
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._policy: OraclePolicy | RandomPolicy | None = None

    @property
    def policy(self) -> OraclePolicy | RandomPolicy | None:
        """Built on first use: an analyzer-only run (NBV) never pays for the look-ahead renderer."""
        if self._policy is None and self._grid is not None and self.space.moves:
            self._policy = (
                OraclePolicy(self.world, self.truth, self.space, self._grid)
                if self.backend == "oracle"
                else RandomPolicy(self.world, self.space, self._grid, self._rng)
            )
        return self._policy

    def _action(self) -> dict[str, object] | None:
        here = self.world.T_base_cam
        self._seen.add(Visit(len(self._seen.visits), "here", as_xyz(here[:3, 3]), *_rotations_of(here)))
        choice = self.policy.choose(self._seen) if self.policy is not None else Choice(None, "no action space")
        if choice.action is None:
            return None
        a = choice.action
        out: dict[str, object] = {"reasoning": choice.reasoning}
        if self.space.target == "vertex":
            out["vertex"] = a.vertex
        else:
            out["point"] = list(a.grid_coords)
        if "x" in self.space.rotations:
            out["rot_x_deg"] = a.rot_x_deg
        if "y" in self.space.rotations:
            out["rot_y_deg"] = a.rot_y_deg
        return out

    def send(
        self, conversation: Conversation, *, schema: dict, schema_name: str, params: dict, timeout_s: float
    ) -> RawReply:
        properties = schema.get("properties", {})
        reply: dict[str, object] = {}
        if "answerable" in properties:
            answerable, answer, confidence, reasoning = self.analyzer.analyze()
            reply.update(answerable=answerable, answer=answer, confidence=confidence, reasoning=reasoning)
            if "action" in properties:
                reply["action"] = None if answerable else self._action()
        else:
            action = self._action()
            if action is None:
                return RawReply(text=None, refusal="no reachable unvisited candidate")
            reply.update(action)
        return RawReply(text=json.dumps(reply), tokens_in=0, tokens_out=0)


def _rotations_of(T_base_cam: np.ndarray) -> tuple[int, int]:
    """The (rot_x_deg, rot_y_deg) of a look-down-and-rotate orientation, rounded to degrees."""
    z = T_base_cam[:3, 2]  # optical axis: (-sin ry cos rx, sin rx, -cos ry cos rx)
    rx = np.degrees(np.arcsin(np.clip(z[1], -1.0, 1.0)))
    ry = np.degrees(np.arctan2(-z[0], -z[2]))
    return int(round(rx)), int(round(ry))
