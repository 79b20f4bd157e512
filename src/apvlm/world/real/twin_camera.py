"""The twin camera: the digital twin's wrist-camera render, standing in for a real camera.

With an arm but no camera (``--camera twin``), a real world looks through its twin: the
:class:`~apvlm.world.real.world.RealWorld` sets the twin's joints to the arm's measured joints
before each capture, and this camera renders the twin there. The image shows the simulated
scene, not the real table; it lets the arm, the hand-eye chain and the agent be tried together.
"""

from __future__ import annotations

from apvlm.world.real.devices import Frame
from apvlm.world.sim.world import SimWorld

__all__ = ["TwinCamera"]


class TwinCamera:
    """A :class:`~apvlm.world.real.devices.Camera` that renders the twin at its current joints.

    Args:
        twin: The real world's digital twin; its configuration is whatever the caller last set.

    Attributes:
        name: ``"twin"``.
        intrinsics: The twin's wrist-camera intrinsics.
    """

    name = "twin"

    def __init__(self, twin: SimWorld) -> None:
        self.twin = twin
        self.intrinsics = twin.intrinsics

    def capture(self, *, depth: bool = False) -> Frame:
        """RGB (and, when asked, depth) rendered from the twin's wrist camera at the twin's joints."""
        observation = self.twin.observe(depth=depth)
        return Frame(rgb=observation.rgb, depth=observation.depth)

    def close(self) -> None:
        """Nothing to release: the twin belongs to the real world, which closes it."""
