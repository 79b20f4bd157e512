"""A stand-in for hardware in RealWorld's own tests: a second simulated copy of the arm.

:class:`KinematicArm` is an :class:`~apvlm.world.real.devices.Arm` whose "controller" is a
SimWorld moved kinematically, waypoint by waypoint; :class:`RenderedCamera` renders that copy's
wrist camera (which may be mounted elsewhere than the twin believes, like a bad calibration).
The drivers themselves are tested against franky-sim and the fake UR controller.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from apvlm.world.real.devices import ArmFault, Frame
from apvlm.world.sim.world import SimWorld


class KinematicArm:
    """An arm whose controller frames are the model's own (identity ControllerFrames)."""

    name = "kinematic"

    def __init__(self, hardware: SimWorld, *, seconds_per_waypoint: float = 0.0, command_delay_s: float = 0.0) -> None:
        self.hardware = hardware
        self.dof = len(hardware.arm_joints)
        self.seconds_per_waypoint = seconds_per_waypoint
        self.command_delay_s = command_delay_s  # between follow() and the motion starting, as a driver's set-up
        self.moving = False
        self.fault_at: int | None = None  # raise a reflex at this waypoint of a follow() ...
        self.fault_from_call = 0  # ... from this follow() call on (0: the next one)
        self.followed: list[np.ndarray] = []
        self.stops = 0
        self._stop = threading.Event()

    def joint_positions(self) -> np.ndarray:
        return self.hardware.arm_joints

    def flange_pose(self) -> np.ndarray:
        return self.hardware.T_base_flange

    def follow(self, q_path: np.ndarray) -> None:
        self.followed.append(np.array(q_path))
        time.sleep(self.command_delay_s)  # a stop() now finds nothing moving, as with a real driver
        self._stop.clear()
        self.moving = True
        try:
            for k, q in enumerate(q_path):
                if self.fault_at == k and len(self.followed) > self.fault_from_call:
                    self.fault_at = None
                    raise ArmFault("reflex", "cartesian_reflex (injected)", recovered=True)
                if self._stop.wait(self.seconds_per_waypoint):
                    raise ArmFault("stopped", "stop() was called")
                self.hardware.set_arm_joints(q)
        finally:
            self.moving = False

    def stop(self) -> None:
        """Stops a running motion; a stop with nothing moving does nothing (as franky's and ur_rtde's)."""
        self.stops += 1
        if self.moving:
            self._stop.set()

    def versions(self) -> dict[str, str]:
        return {"driver": "kinematic test double"}

    def close(self) -> None:
        pass


class RenderedCamera:
    """The hardware copy's wrist camera."""

    name = "rendered"

    def __init__(self, hardware: SimWorld) -> None:
        self.hardware = hardware
        self.intrinsics = hardware.intrinsics
        self.captures = 0

    def capture(self, *, depth: bool = False) -> Frame:
        self.captures += 1
        obs = self.hardware.observe(depth=depth)
        return Frame(obs.rgb, obs.depth)

    def close(self) -> None:
        pass


def wait_until(predicate, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise TimeoutError
        time.sleep(0.005)
