"""A real arm with a camera on its flange, driven by the agent exactly like the simulated world.

:class:`RealWorld` composes an :class:`~apvlm.world.real.devices.Arm`, a
:class:`~apvlm.world.real.devices.Camera`, the hand-eye transform (the camera in the driver's
flange frame, :mod:`apvlm.world.real.handeye`) and a digital twin: a
:class:`~apvlm.world.sim.world.SimWorld` of the same scene file on the arm's model, with its
camera mounted where the hand-eye transform puts it.

- **Every target is planned in the twin before anything moves.** The twin is first put at the
  arm's measured joints; then the same bounds, IK and collision checks as in simulation (table,
  the robot itself, the scene file's objects) accept or refuse the target, with the same
  reasons. The arm then follows the twin's joint path (thinned to the waypoints a driver needs,
  and checked again as thinned).
- **The camera pose comes from the arm, not from the twin:** the driver's measured flange pose
  composed with the hand-eye transform. A calibration error then shows in the overlay's marker
  check (and in :func:`~apvlm.world.check.check_world`'s ``frames`` check) instead of being hidden.
- **Safety** (:class:`~apvlm.world.real.safety.Safety`): a workspace box, the arm's speed as a fraction of its maximum, a
  confirmation before each motion (the caller's ``confirm``), a dry run that plans and shows but
  never commands the arm, and Ctrl-C stopping the arm at once. A fault while moving (a reflex, a
  protective stop, a lost link) or a stop ends the episode: :class:`~apvlm.world.WorldHalted`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import invert_transform, path_length, rotation_angle
from apvlm.core.scene import Scene
from apvlm.perception.camera import Intrinsics
from apvlm.perception.marker_layout import MarkerLayout
from apvlm.world.protocol import Motion, Observation, PlanCheck, WorldHalted
from apvlm.world.real.devices import Arm, ArmFault, Camera
from apvlm.world.real.frames import ControllerFrames
from apvlm.world.real.safety import Confirm, MotionPreview, Safety
from apvlm.world.real.waypoints import thin_path

if TYPE_CHECKING:
    from apvlm.world.sim.world import SimWorld

__all__ = ["RealWorld", "STOP_REPEAT_S"]

STOP_REPEAT_S = 0.05
"""After Ctrl-C, how often the arm is told again to stop until its motion has ended [s]."""


class RealWorld:
    """A real arm and camera (see the module docs); a :class:`~apvlm.world.World`.

    Args:
        arm: The connected arm.
        camera: The camera on its flange.
        twin: The digital twin: the scene file on the arm's model, camera mounted by the hand-eye
            transform, bounds the safety workspace (:func:`apvlm.app.worlds.make_real_world`
            builds it so).
        frames: How the driver's frames sit in the twin model.
        T_flange_cam: (4, 4) the hand-eye transform, in the driver's flange frame.
        safety: Workspace, speed, dry run.
        markers: The marker layout on the real table (default: the twin's).
        confirm: Asked before each motion; None moves without asking.
    """

    def __init__(
        self,
        arm: Arm,
        camera: Camera,
        twin: SimWorld,
        *,
        frames: ControllerFrames,
        T_flange_cam: np.ndarray,
        safety: Safety = Safety(),
        markers: MarkerLayout | None = None,
        confirm: Confirm | None = None,
    ) -> None:
        self.arm = arm
        self.camera = camera
        self.twin = twin
        self.frames = frames
        self.T_flange_cam = np.asarray(T_flange_cam, dtype=float)
        self.safety = safety
        self.confirm = confirm
        self.markers = markers if markers is not None else twin.markers
        self.intrinsics: Intrinsics = camera.intrinsics
        self.bounds = safety.workspace
        self.T_base_home = twin.T_base_home
        self.scene: Scene = twin.scene
        mount = invert_transform(frames.T_flange_twinflange) @ self.T_flange_cam
        apart = np.linalg.norm(mount[:3, 3] - twin.T_flange_cam[:3, 3])
        if apart > 1e-6 or rotation_angle(mount[:3, :3], twin.T_flange_cam[:3, :3]) > 1e-6:
            raise ConfigError(
                "the twin's camera mount differs from the hand-eye transform; build it with make_real_world"
            )
        if twin.bounds != safety.workspace:
            raise ConfigError("the twin's bounds differ from the safety workspace; build it with make_real_world")
        if arm.dof != len(twin.arm_joints):
            raise ConfigError(
                f"the {arm.name} arm has {arm.dof} joints, its twin {twin.robot.name} {len(twin.arm_joints)}"
            )
        self._virtual_q: np.ndarray | None = None  # the dry run's joints, in place of the arm's
        self._last: Observation | None = None
        self._halted: str | None = None
        self._measure()
        if safety.dry_run:
            self._virtual_q = self._q.copy()

    # -- state ----------------------------------------------------------------------------------

    def _measure(self) -> None:
        """Read the arm (or the dry run's joints) and put the twin there."""
        if self._virtual_q is not None:
            self._q = self._virtual_q.copy()
            self.twin.set_arm_joints(self._q)
            self._T_base_flange = self.twin.T_base_cam @ invert_transform(self.T_flange_cam)
            return
        self._q = np.asarray(self.arm.joint_positions(), dtype=float)
        self._T_base_flange = self.frames.base_flange(np.asarray(self.arm.flange_pose(), dtype=float))
        self.twin.set_arm_joints(self._q)

    @property
    def T_base_cam(self) -> np.ndarray:
        """The camera pose at the last reading of the arm: measured flange pose times hand-eye."""
        return self._T_base_flange @ self.T_flange_cam

    def flange_pose(self) -> np.ndarray:
        """The driver's flange pose (4, 4) in the base frame, read now (what hand-eye calibration records)."""
        self._measure()
        return self._T_base_flange.copy()

    @property
    def joint_positions(self) -> np.ndarray:
        """The arm's joints at the last reading (dof,) [rad]."""
        return self._q.copy()

    @property
    def placement(self):
        """The scene file's objects as the twin places them, for records that draw the scene."""
        return self.twin.placement

    @property
    def table(self):
        """The twin's table, for records that draw the scene."""
        return self.twin.table

    def close(self) -> None:
        for close in (self.camera.close, self.arm.close, self.twin.close):
            close()

    def __enter__(self) -> RealWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- sensing --------------------------------------------------------------------------------

    def observe(self, *, depth: bool = False) -> Observation:
        """A fresh frame (with depth when asked and the camera has it), with the camera pose measured now."""
        self._measure()
        frame = self.camera.capture(depth=depth)
        self._last = Observation(
            rgb=frame.rgb, depth=frame.depth, T_base_cam=self.T_base_cam, intrinsics=self.intrinsics, q=self._q.copy()
        )
        return self._last

    # -- motion ---------------------------------------------------------------------------------

    def check_camera(self, T_base_cam: np.ndarray) -> PlanCheck:
        """The twin's answer, from the arm's measured joints: bounds, IK, collisions; nothing moves."""
        if self._halted is not None:
            return PlanCheck(False, f"halted: {self._halted}")
        self._measure()
        return self.twin.check_camera(np.asarray(T_base_cam, dtype=float))

    def go_home(self) -> Motion:
        return self.move_camera(self.T_base_home)

    def approach_path(self) -> np.ndarray:
        """The twin's :meth:`~apvlm.world.sim.world.SimWorld.approach_path`: the planned path from
        the arm model's ready configuration to the home view (a real arm starts wherever it was)."""
        return self.twin.approach_path()

    def move_camera(self, T_base_cam: np.ndarray) -> Motion:
        """Plan in the twin from the measured joints, show it (``confirm``), then follow it.

        Raises:
            WorldHalted: The arm faulted, the operator stopped it (Ctrl-C, ``stop``), or an
                earlier motion halted the world.
        """
        if self._halted is not None:
            raise WorldHalted(f"the world halted earlier: {self._halted}")
        T = np.asarray(T_base_cam, dtype=float)
        self._measure()
        outside = self.twin.outside(T)
        if outside is not None:
            return _refused(outside)
        plan = self.twin.plan_camera(T)
        if not plan.ok:
            return _refused(plan.reason)
        ids = self.twin.built.qpos_ids
        q_path = plan.q_path.copy()
        q_path[0, ids] = self._q  # the plan starts where the arm is
        waypoints = thin_path(q_path, self.twin.planner)[:, ids]
        camera_path = np.array([self.twin.planner.camera_pose(q)[:3, 3] for q in q_path])
        leaves = [p for p in camera_path if not self.bounds.contains(p)]
        if leaves:  # the simulator checks targets only; hardware keeps the whole path in the box
            return _refused(f"outside workspace: the camera path leaves the box at {np.round(leaves[0], 3).tolist()} m")
        preview = MotionPreview(T, camera_path, waypoints, path_length(camera_path), self._last)
        if self.confirm is not None:
            answer = self.confirm(preview)
            if answer == "skip":
                return _refused("skipped by the operator")
            if answer == "stop":
                self._halt("stopped by the operator before a motion")
        start = time.perf_counter()
        if self._virtual_q is not None:
            self._virtual_q = waypoints[-1].copy()
        else:
            self._follow(waypoints)
        self._measure()
        camera_path[-1] = self.T_base_cam[:3, 3]  # where the camera really arrived
        return Motion(True, None, camera_path, path_length(camera_path), time.perf_counter() - start)

    def _halt(self, reason: str) -> None:
        self._halted = reason
        raise WorldHalted(reason)

    def _follow(self, waypoints: np.ndarray) -> None:
        """Follow ``waypoints`` on a worker thread, so that Ctrl-C here stops the arm at once.

        After Ctrl-C the arm is told to stop again every :data:`STOP_REPEAT_S` until its motion has
        ended, so that a stop arriving before the driver has commanded the motion still ends it; the
        world then waits at most ``safety.stop_timeout_s`` for the arm to come to rest.
        """
        failure: list[BaseException] = []
        done = threading.Event()  # set by the worker itself: Thread.join is unreliable under Ctrl-C

        def run() -> None:
            try:
                self.arm.follow(waypoints)
            except BaseException as exc:  # handed to the calling thread
                failure.append(exc)
            finally:
                done.set()

        worker = threading.Thread(target=run, name="apvlm-arm", daemon=True)
        try:
            worker.start()
            while not done.wait(0.02):
                pass
        except KeyboardInterrupt:
            rested = self._stop_until(done)
            self._measure_quietly()
            self._halt(
                "stopped by the operator (Ctrl-C) while moving"
                + ("" if rested else f"; the arm did not report rest within {self.safety.stop_timeout_s} s")
            )
        if failure:
            exc = failure[0]
            self._measure_quietly()
            if isinstance(exc, ArmFault):
                self._halt(f"the {self.arm.name} arm stopped while moving: {exc}")
            raise exc

    def _stop_until(self, done: threading.Event) -> bool:
        """Tell the arm to stop, again and again, until its motion ended (True) or the timeout passed."""
        deadline = time.monotonic() + self.safety.stop_timeout_s
        while True:
            try:
                self.arm.stop()
            except KeyboardInterrupt:
                continue  # a second Ctrl-C: keep stopping
            except Exception:  # a lost link; the controller stops the arm itself
                pass
            try:
                if done.wait(STOP_REPEAT_S):
                    return True
            except KeyboardInterrupt:
                continue
            if time.monotonic() > deadline:
                return False

    def _measure_quietly(self) -> None:
        """Read where a stopped arm is, for the record; a lost link leaves the last reading."""
        with contextlib.suppress(Exception):  # the link may be what failed; the halt's reason says so
            self._measure()


def _refused(reason: str | None) -> Motion:
    return Motion(False, reason, np.empty((0, 3)), 0.0, 0.0)
