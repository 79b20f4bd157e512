"""The one place that builds a world: the robots there are, and a simulated world for a trial.

Code above this module drives a :class:`~apvlm.world.World` and never names the simulator.
"""

from __future__ import annotations

from apvlm.core.scene import Scene
from apvlm.world.sim.robots import ROBOTS as _ROBOT_SPECS
from apvlm.world.sim.world import SimWorld

__all__ = ["ROBOTS", "make_world"]

ROBOTS: tuple[str, ...] = tuple(_ROBOT_SPECS)
"""The robot names every command and sweep file accepts, from the robot models themselves."""


def make_world(scene: Scene, robot: str, *, seed: int | None) -> SimWorld:
    """The simulated world of one trial: ``scene`` on ``robot``, jittered by ``seed``."""
    return SimWorld(scene, robot, seed=seed)
