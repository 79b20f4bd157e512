"""Worlds the agent acts in: the MuJoCo simulation (``apvlm.world.sim``) and real arms.

:class:`World` is what the agent drives, :class:`GroundTruth` what only the oracle, the metrics
and the baselines read, and :func:`check_world` holds an implementation to the contract.
"""

from apvlm.world.check import WorldCheckError, check_world
from apvlm.world.ground_truth import GroundTruth, ObjectPose, WorldWithTruth
from apvlm.world.protocol import Motion, Observation, PlanCheck, WorkspaceBounds, World

__all__ = [
    "GroundTruth",
    "Motion",
    "ObjectPose",
    "Observation",
    "PlanCheck",
    "WorkspaceBounds",
    "World",
    "WorldCheckError",
    "WorldWithTruth",
    "check_world",
]
