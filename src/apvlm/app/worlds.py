"""The one place that builds a world: the robots there are, and a simulated world for a trial.

Code above this module drives a :class:`~apvlm.world.World` and never names the simulator.
The simulator is imported when a world is built, so that reading :data:`ROBOTS` (the CLI's
``--robot`` choices) stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from apvlm.world.sim.robots import ROBOTS as _ROBOT_SPECS

if TYPE_CHECKING:
    from apvlm.core.scene import Scene
    from apvlm.world.sim.world import SimWorld

__all__ = ["ROBOTS", "make_world"]

ROBOTS: tuple[str, ...] = tuple(_ROBOT_SPECS)
"""The robot names every command and sweep file accepts, from the robot models themselves."""


def make_world(scene: Scene, robot: str, *, seed: int | None = None) -> SimWorld:
    """The simulated world of one trial: ``scene`` on ``robot``, jittered by ``seed`` (None: as written)."""
    from apvlm.world.sim.world import SimWorld

    return SimWorld(scene, robot, seed=seed)
