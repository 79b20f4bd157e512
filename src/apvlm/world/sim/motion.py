"""Motion of the simulated arm: IK for a camera-pose target, collision checks, joint paths.

IK is closed-form (:mod:`apvlm.world.sim.analytic_ik`): every configuration within the joint
limits that puts the camera at the target (on the Franka arms, with joint 7 on a 1-degree grid).
:class:`MotionPlanner` takes the collision-free one nearest the start configuration, checking
contacts in order of distance with a bounded number of checks. Paths are tried in order: the
straight line in joint space to that solution and the camera's straight line in Cartesian space
(tracked by the closed form, at each waypoint the solution nearest the previous configuration),
the one with the shorter camera path winning; then the joint-space path through the home
configuration. Each is sampled finely and checked for contacts of the arm (camera housing
included) with the table and the objects, and for self-contacts. Nothing is executed here: the
planner only says what would happen.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import make_transform, path_length, rotation_angle, slerp
from apvlm.world.sim.analytic_ik import ACCURACY, arm_ik
from apvlm.world.sim.builder import WRIST_SITE, BuiltModel

__all__ = ["IKResult", "Plan", "MotionPlanner"]


@dataclass(frozen=True)
class IKResult:
    """Outcome of an IK solve.

    Attributes:
        ok: The target was reached by a collision-free configuration.
        q: (nq,) the configuration: the chosen solution; the nearest colliding one when every
            solution collides; the start configuration when none reaches the target.
        position_error: Camera position error [m] of ``q``.
        orientation_error: Camera orientation error [rad] of ``q``.
        reason: Why it failed (``unreachable``, ``collision: <geoms>``), ``None`` when ok.
    """

    ok: bool
    q: np.ndarray
    position_error: float
    orientation_error: float
    reason: str | None = None

    def __post_init__(self) -> None:
        if self.ok != (self.reason is None):  # a refusal the planner cannot explain is a bug
            raise ApvlmError(
                f"an IK result has a reason exactly when it failed, got ok={self.ok}, reason={self.reason!r}"
            )


@dataclass(frozen=True)
class Plan:
    """A checked joint path to a camera target, or why there is none.

    Attributes:
        ok: The path exists and is collision-free.
        q_path: (N, nq) configurations from the current one to the goal; empty when not ok.
        reason: ``None`` when ok, else ``unreachable``, ``collision at goal: ...``,
            ``collision on path: ...``.
        ik: The IK result behind the plan.
    """

    ok: bool
    q_path: np.ndarray
    reason: str | None
    ik: IKResult


class MotionPlanner:
    """IK and path checks on one compiled model.

    Args:
        built: The compiled model and its indices.
        arm: The robot's name (for the closed form's messages).
        path_step: Largest joint change between two checked path samples [rad].
        max_checks: Contact checks one solve makes at most before it refuses the target for
            collision (each an ``mj_kinematics`` and ``mj_collision``, 50-100 us).
        check_spacing: A solution within this of one found colliding (in every joint) [rad] is
            not checked: the Franka's solutions come in branches sampled 1 degree of joint 7
            apart, whose neighbours collide alike.
        max_jump: Largest joint change between two waypoints of the Cartesian path [rad]; a
            larger one means the closed form's nearest solution is on another branch.

    Raises:
        ApvlmError: The arm is of no shape :mod:`apvlm.world.sim.analytic_ik` solves, or its
            kinematics differ from the closed form's.
    """

    def __init__(
        self,
        built: BuiltModel,
        *,
        arm: str,
        path_step: float = 0.02,
        max_checks: int = 48,
        check_spacing: float = np.deg2rad(3.0),
        max_jump: float = 0.3,
    ) -> None:
        self.built = built
        self.model = built.model
        self.path_step = path_step
        self.max_checks = max_checks
        self.check_spacing = check_spacing
        self.max_jump = max_jump
        self._data = mujoco.MjData(self.model)
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, WRIST_SITE)
        self.home_q = self.model.key_qpos[0].copy() if self.model.nkey else np.zeros(self.model.nq)
        robot = np.isin(np.arange(self.model.nbody), sorted(built.robot_bodies))
        self._robot_geom = robot[self.model.geom_bodyid]  # by geom: it belongs to the arm
        self._geom_names = [self._geom_name(g) for g in range(self.model.ngeom)]
        self._apply_fixed(self.home_q)
        self._ik = arm_ik(self.model, self.home_q, built.qpos_ids, self._site, arm)
        self._camera_geom, self._unavoidable_depth = self._camera_rigid_geoms()

    def _rigid_root(self, body: int) -> int:
        """The topmost body of the rigid group holding ``body``: joined to it by no arm joint
        (welded, or moved only by joints held by ``fixed_qpos``)."""
        model = self.model
        while body != 0:
            joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
            if not all(int(model.jnt_qposadr[j]) in self.built.fixed_qpos for j in joints):
                break  # a joint that moves it relative to its parent
            body = int(model.body_parentid[body])
        return body

    def _camera_rigid_geoms(self) -> tuple[np.ndarray, float]:
        """The geoms rigidly attached to the camera, and how deep they must sink into the table or
        an object at one solution for a camera target so that every solution for it makes them
        touch too.

        The attached geoms are those of the camera site's body and of the bodies joined to it by
        no arm joint (welded, or moved only by joints held by ``fixed_qpos``: fingers): the target
        fixes their pose. Two solutions for the same target (each within
        :data:`~apvlm.world.sim.analytic_ik.ACCURACY` of it) move a point of them at distance
        ``r`` from the camera by at most ``2 ACCURACY (1 + r)``, and a penetration depth changes
        by at most that much; 1 mm more covers the collision detector's approximations.

        Returns:
            A (ngeom,) mask of the attached geoms, and that depth [m].
        """
        model = self.model
        top = self._rigid_root(int(model.site_bodyid[self._site]))
        bodies = [b for b in range(1, model.nbody) if self._rigid_root(b) == top]
        geom = np.isin(model.geom_bodyid, bodies) & ((model.geom_contype != 0) | (model.geom_conaffinity != 0))
        self._data.qpos[:] = self.home_q
        mujoco.mj_kinematics(model, self._data)
        reach = np.linalg.norm(self._data.geom_xpos[geom] - self._data.site_xpos[self._site], axis=1)
        radius = float(np.max(reach + model.geom_rbound[geom], initial=0.0))
        return geom, 2.0 * ACCURACY * (1.0 + radius) + 1e-3

    # -- kinematics ---------------------------------------------------------------------------

    def _apply_fixed(self, q: np.ndarray) -> np.ndarray:
        for adr, value in self.built.fixed_qpos.items():
            q[adr] = value
        return q

    def camera_pose(self, q: np.ndarray) -> np.ndarray:
        """T_base_cam (4, 4), OpenCV axes, at configuration ``q``."""
        self._data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self._data)
        return make_transform(self._data.site_xmat[self._site].reshape(3, 3), self._data.site_xpos[self._site])

    def contacts(self, q: np.ndarray) -> list[str]:
        """Penetrating contacts of the arm at ``q``, as distinct ``"part1|part2"`` names."""
        return self._contacts(q)[0]

    def _contacts(self, q: np.ndarray) -> tuple[list[str], bool]:
        """:meth:`contacts`, and whether one of them is unavoidable at ``q``'s camera pose: a geom
        attached to the camera sunk deeper than :meth:`_camera_rigid_geoms`'s depth into the
        table or an object, so that no other configuration reaching that pose is free."""
        self._data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_collision(self.model, self._data)
        if not self._data.ncon:
            return [], False
        contact = self._data.contact  # read as arrays: a loop over its structs is 20x slower
        geom1, geom2, dist = contact.geom1, contact.geom2, contact.dist
        robot1, robot2 = self._robot_geom[geom1], self._robot_geom[geom2]
        hit = (dist < 0.0) & (robot1 | robot2)
        hits: list[str] = []
        for g1, g2 in zip(geom1[hit].tolist(), geom2[hit].tolist(), strict=True):
            pair = f"{self._geom_names[g1]}|{self._geom_names[g2]}"
            if pair not in hits:
                hits.append(pair)
        camera = (self._camera_geom[geom1] & ~robot2) | (self._camera_geom[geom2] & ~robot1)
        return hits, bool(np.any(camera & (dist < -self._unavoidable_depth)))

    def _geom_name(self, geom: int) -> str:
        """A readable name for a geom: the object (``tin``), ``table``, or the robot body it belongs to."""
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        if name:
            return name.split("/")[0]
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, int(self.model.geom_bodyid[geom]))

    # -- IK -------------------------------------------------------------------------------------

    def _errors(self, q: np.ndarray, T_target: np.ndarray) -> tuple[float, float]:
        T = self.camera_pose(q)
        return float(np.linalg.norm(T[:3, 3] - T_target[:3, 3])), rotation_angle(T[:3, :3], T_target[:3, :3])

    def _configuration(self, q_start: np.ndarray, arm: np.ndarray) -> np.ndarray:
        """``q_start`` with the arm joints at ``arm`` (and the held joints at their values)."""
        q = q_start.copy()
        q[self.built.qpos_ids] = arm
        return self._apply_fixed(q)

    def solve(self, T_base_cam: np.ndarray, *, q_start: np.ndarray) -> IKResult:
        """A collision-free configuration putting the camera at ``T_base_cam``, or why not.

        Of the closed form's solutions, the collision-free one nearest ``q_start`` in joint space
        wins. Contacts are checked in order of distance from ``q_start``, skipping a solution
        within :attr:`check_spacing` of one found colliding, and at most :attr:`max_checks`
        times; the nearest colliding solution is the answer when none checked is free, at once
        when its camera is unavoidably in contact (:meth:`_camera_rigid_geoms`). With no solution
        the answer is ``unreachable`` and ``q_start``.
        """
        start = q_start[self.built.qpos_ids]
        solutions = self._ik.solve(T_base_cam, start)
        if not len(solutions):
            pe, oe = self._errors(q_start, T_base_cam)
            return IKResult(False, q_start.copy(), pe, oe, "unreachable")
        order = np.argsort(np.linalg.norm(solutions - start, axis=1), kind="stable")
        skip = np.zeros(len(solutions), dtype=bool)
        nearest: tuple[np.ndarray, list[str]] | None = None
        checks = 0
        for i in order.tolist():
            if skip[i]:
                continue
            q = self._configuration(q_start, solutions[i])
            hits, unavoidable = self._contacts(q)
            if not hits:
                pe, oe = self._errors(q, T_base_cam)
                return IKResult(True, q, pe, oe)
            nearest = nearest or (q, hits)
            checks += 1
            if unavoidable or checks >= self.max_checks:
                break
            skip |= np.max(np.abs(solutions - solutions[i]), axis=1) < self.check_spacing
        assert nearest is not None
        q, hits = nearest
        pe, oe = self._errors(q, T_base_cam)
        return IKResult(False, q, pe, oe, "collision: " + ", ".join(hits[:6]))

    # -- paths ----------------------------------------------------------------------------------

    def _segment(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        steps = max(1, int(np.ceil(np.max(np.abs(q1 - q0)) / self.path_step)))
        return q0 + np.linspace(0.0, 1.0, steps + 1)[:, None] * (q1 - q0)

    def _first_collision(self, path: np.ndarray) -> list[str]:
        for q in path:
            hits = self.contacts(q)
            if hits:
                return hits
        return []

    def plan(
        self,
        T_base_cam: np.ndarray,
        *,
        q_start: np.ndarray,
        shortest: bool = True,
    ) -> Plan:
        """Check that the camera can go from ``q_start`` to ``T_base_cam``; the path if so.

        With ``shortest=False`` the path is the first collision-free one found, not the one
        with the shorter camera path (``ok`` and ``reason`` are the same): for checks that only
        ask whether a path exists, spared the Cartesian path's IK when the joint line is free.
        """
        ik = self.solve(T_base_cam, q_start=q_start)
        if ik.reason is not None:  # not ok (see IKResult)
            reason = ik.reason if ik.reason == "unreachable" else ik.reason.replace("collision", "collision at goal")
            return Plan(False, np.empty((0, self.model.nq)), reason, ik)
        direct = self._segment(q_start, ik.q)
        hits = self._first_collision(direct)
        if not hits and not shortest:
            return Plan(True, direct, None, ik)
        cartesian = self._cartesian_path(q_start, T_base_cam)
        candidates = [p for p in ([] if hits else [direct]) + [cartesian] if p is not None]
        if candidates:  # the shorter camera path wins: the joint line can swing the camera far
            best = min(candidates, key=self._camera_travel)
            return Plan(True, best, None, ik)
        via_home = np.vstack([self._segment(q_start, self.home_q), self._segment(self.home_q, ik.q)[1:]])
        if not self._first_collision(via_home):
            return Plan(True, via_home, None, ik)
        return Plan(False, np.empty((0, self.model.nq)), "collision on path: " + ", ".join(hits[:6]), ik)

    def _camera_travel(self, path: np.ndarray) -> float:
        return path_length(np.array([self.camera_pose(q)[:3, 3] for q in path]))

    def _cartesian_path(self, q_start: np.ndarray, T_goal: np.ndarray) -> np.ndarray | None:
        """Collision-free joint path tracking the camera's straight line (and slerp) to ``T_goal``;
        None if lost or in collision, found out segment by segment as the line is tracked (a
        colliding path stops at its first colliding segment).

        Waypoints are 1 cm or 2 degrees apart; at each the solution nearest the previous
        configuration is taken, of those the closed form gives for the waypoints ahead at once
        (:meth:`~apvlm.world.sim.analytic_ik.FrankaIK.track`: the Franka's joint 7 near where
        it is), solved again from a waypoint where none is within :attr:`max_jump` of the
        previous configuration in every joint, then (the Franka) with joint 7 anywhere on its
        grid. A waypoint with no solution within :attr:`max_jump` (a change of branch) loses the
        line.
        """
        T_start = self.camera_pose(q_start)
        distance = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
        angle = rotation_angle(T_start[:3, :3], T_goal[:3, :3])
        n = max(2, int(np.ceil(max(distance / 0.01, angle / np.deg2rad(2.0)))))
        fractions = np.linspace(0.0, 1.0, n + 1)[1:]
        waypoints = np.array(
            [
                make_transform(slerp(T_start[:3, :3], T_goal[:3, :3], s), (1 - s) * T_start[:3, 3] + s * T_goal[:3, 3])
                for s in fractions
            ]
        )
        previous = q_start[self.built.qpos_ids]
        solutions, which = self._ik.track(waypoints, previous)
        first = 0  # the waypoint those solutions start at
        path, segments = [q_start], []
        for k in range(n):
            arm = self._nearest(solutions[which == k - first], previous)
            if arm is None:  # lost where the solutions were found: solve the rest from here
                solutions, which = self._ik.track(waypoints[k:], previous)
                first = k
                arm = self._nearest(solutions[which == 0], previous)
            if arm is None:
                arm = self._nearest(self._ik.solve(waypoints[k], previous), previous)
                if arm is None:
                    return None
                solutions, which = self._ik.track(waypoints[k:], arm)
                first = k
            q = self._configuration(path[-1], arm)
            segment = self._segment(path[-1], q)[:-1]
            if self._first_collision(segment):
                return None
            path.append(q)
            segments.append(segment)
            previous = arm
        if self.contacts(path[-1]):
            return None
        return np.vstack([*segments, path[-1][None]])

    def _nearest(self, solutions: np.ndarray, previous: np.ndarray) -> np.ndarray | None:
        """Of ``solutions`` (M, n) (each joint in its representation nearest ``previous``), the
        one nearest ``previous`` (n,) in joint space, if it is within :attr:`max_jump` in every
        joint; else None."""
        solutions, _ = self._ik.chain.represent(solutions, previous)
        if not len(solutions):
            return None
        best = solutions[int(np.argmin(np.linalg.norm(solutions - previous, axis=1)))]
        return best if float(np.max(np.abs(best - previous))) <= self.max_jump else None
