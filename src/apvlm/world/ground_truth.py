"""What only a simulator knows: where the objects really are, what a view shows, the goal view.

The agent never sees a :class:`GroundTruth`. The ground-truth policies (``oracle``,
``random``), the episode's scoring (success against the accepted answers; PE / OE / OSR against
the trial's derived reference view, :mod:`apvlm.episode.reference`, which this module's renders
and reachability checks find, and against the scene's ``[goal]`` view, the other convention:
``--reference goal``) and the baselines' ground-truth backends read it. :class:`SimWorld`
(:mod:`apvlm.world.sim.world`) is both a :class:`~apvlm.world.World` and a :class:`GroundTruth`.

Identifiability (as the paper's oracle needs it): the target counts as identifiable from a view
when it covers at least :attr:`GroundTruth.answerable_pixels` of the image. A count query is
about a *group*, the n objects it counts (:attr:`~apvlm.core.scene.Scene.target_group`): its
pixels are n times those of its least visible member, so it is identifiable when each member
covers at least 1 / n of the threshold (for n = 1, the target's own pixels).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from apvlm.core.scene import Scene
from apvlm.world.protocol import Observation, PlanCheck, World

__all__ = ["ObjectPose", "GroundTruth", "WorldWithTruth"]


@dataclass(frozen=True)
class ObjectPose:
    """Where one object of the scene is in this trial, and how big it is.

    Attributes:
        name: The object's name in the scene file.
        inside: The container it rests in, or ``None`` for an object on the table.
        T_base_obj: (4, 4) object pose in the base frame; the object frame has its origin at the
            bottom centre and its z axis up through the opening (for containers).
        footprint_radius: Radius of the smallest vertical cylinder (object frame) holding it [m].
        half_height: Half of its height when resting [m].
    """

    name: str
    inside: str | None
    T_base_obj: np.ndarray = field(repr=False)
    footprint_radius: float
    half_height: float

    @property
    def centre_base(self) -> np.ndarray:
        """(3,) the object's centre [m, base frame]: half its height up its own z axis."""
        return (self.T_base_obj @ np.array([0.0, 0.0, self.half_height, 1.0]))[:3]


class GroundTruth(Protocol):
    """The simulator's ground truth of one trial (see the module docs).

    Attributes:
        scene: The scene as run: its query, accepted answers, objects and target.
        T_base_goal: (4, 4) the trial's goal view (OpenCV axes, base frame): the scene's
            ``[goal]``, PE / OE / OSR's reference under ``--reference goal`` and the fallback
            when no reference view can be derived (:mod:`apvlm.episode.reference`).
        answerable_pixels: Pixels the target (group) must cover (at the wrist camera's
            resolution) to count as identifiable.
    """

    scene: Scene

    @property
    def T_base_goal(self) -> np.ndarray: ...

    @property
    def answerable_pixels(self) -> int: ...

    @property
    def trial_key(self) -> str:
        """A name for this trial's ground truth (scene, robot, camera, placement): equal keys, equal
        truths. What per-trial facts shared by every method of a trial are cached by."""
        ...

    def objects(self) -> tuple[ObjectPose, ...]:
        """Every object of the scene as placed for this trial, in the scene file's order."""
        ...

    def object_pose(self, name: str) -> ObjectPose:
        """The object called ``name`` as placed for this trial."""
        ...

    def visible_pixels(self, T_base_cam: np.ndarray | None = None) -> dict[str, int]:
        """Pixels showing each object (by name), from the wrist camera or from ``T_base_cam`` (4, 4)."""
        ...

    def target_pixels(self, T_base_cam: np.ndarray | None = None, *, downscale: int = 1) -> int:
        """Pixels showing the target, from the wrist camera or from ``T_base_cam`` (4, 4): for a
        group of n, n times those of its least visible member (see the module docs).

        With ``downscale`` k > 1 the count comes from a render k times smaller in each
        direction, scaled back to the full resolution and rounded: a cheap look-ahead estimate.
        The arm stays where it is (and may be in view).
        """
        ...

    def target_pixels_arm_at_home(self, T_base_cam: np.ndarray, *, downscale: int = 1) -> int:
        """:meth:`target_pixels` from ``T_base_cam`` (4, 4) with the arm at its home configuration.

        The same count wherever the arm is now: what a reference view shared by every method of
        a trial is chosen by. The arm is put back where it was.
        """
        ...

    def check_camera_from_home(self, T_base_cam: np.ndarray) -> PlanCheck:
        """Whether the camera could move from the home view to ``T_base_cam`` (4, 4).

        Bounds, IK and collisions as :meth:`~apvlm.world.World.check_camera` checks them, but
        planned from the home configuration: the same answer wherever the arm is now and whatever
        was planned before. The arm does not move.
        """
        ...

    def target_identifiable(self, T_base_cam: np.ndarray | None = None) -> bool:
        """Whether the target (group) covers at least :attr:`answerable_pixels` from this view."""
        ...

    def render_view(self, T_base_cam: np.ndarray, *, depth: bool = False) -> Observation:
        """What a free camera with the wrist camera's intrinsics sees from ``T_base_cam`` (4, 4).

        For fixed baseline cameras and look-ahead; the arm does not move (and may be in view).
        """
        ...


class WorldWithTruth(World, GroundTruth, Protocol):
    """A world that is also its own ground truth, as the simulator is.

    What the place that builds worlds hands out; code that runs an episode passes the one object
    as the ``world`` the agent drives and as the ``truth`` that scores it.
    """
