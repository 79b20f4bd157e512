"""Motion of the simulated arm: IK for a camera-pose target, collision checks, joint paths.

mink is a local solver, so :class:`MotionPlanner` tries several seeds (the current
configuration, the home configuration, then seeded random configurations) and accepts a
solution only when the camera reaches the target within tolerance. Paths are tried in order: the
straight line in joint space to that solution and the camera's straight line in Cartesian space
(tracked by IK from the current configuration), the one with the shorter camera path winning;
then the joint-space path through the home configuration. Each is sampled finely and checked for contacts of the arm (camera housing
included) with the table and the objects, and for self-contacts. Nothing is executed here: the
planner only says what would happen.

Before the search, a target that the arm's geometry proves out of reach (see
:meth:`MotionPlanner._shoulder_cylinder`) is refused without it. A solve from one seed is a pure
function of the seed, the target and the arm, and the process keeps the last few thousand
(:data:`_SOLVES`).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass

import daqp
import mink
import mujoco
import numpy as np

from apvlm.core.errors import ApvlmError
from apvlm.core.geometry import make_transform, matrix_to_quat, path_length, rotation_angle
from apvlm.world.sim.builder import WRIST_SITE, BuiltModel

__all__ = ["IKResult", "Plan", "MotionPlanner"]

_SOLVES: OrderedDict[bytes, np.ndarray] = OrderedDict()
_SOLVES_SIZE = 4096
"""IK solves a process keeps (see :meth:`MotionPlanner._solve_from`), the most recently used: a
sweep's worlds of one robot plan the same targets from the same seeds again and again (the
methods of a trial share its reference views; a check and the move that follows it share their
first two seeds); about 70 bytes of key and a configuration each."""
_SOLVES_LOCK = threading.Lock()


@dataclass(frozen=True)
class IKResult:
    """Outcome of an IK solve.

    Attributes:
        ok: The target was reached within tolerance by a collision-free configuration.
        q: (nq,) best configuration found (reached or not; the start configuration for a target
            proved out of reach, which no configuration reaches).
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
        position_tolerance: Accepted camera position error [m].
        orientation_tolerance: Accepted camera orientation error [rad].
        seeds: Random seeds tried after the current and home configurations; three times as many
            when the pose was reached but only by colliding configurations.
        max_iterations: IK iterations per seed.
        path_step: Largest joint change between two checked path samples [rad].
    """

    def __init__(
        self,
        built: BuiltModel,
        *,
        position_tolerance: float = 5e-4,
        orientation_tolerance: float = np.deg2rad(0.25),
        seeds: int = 8,
        max_iterations: int = 150,
        path_step: float = 0.02,
    ) -> None:
        self.built = built
        self.model = built.model
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance
        self.seeds = seeds
        self.max_iterations = max_iterations
        self.path_step = path_step
        self._data = mujoco.MjData(self.model)
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, WRIST_SITE)
        self._configuration = mink.Configuration(self.model)
        self._task = mink.FrameTask(WRIST_SITE, "site", position_cost=1.0, orientation_cost=0.3, lm_damping=1e-3)
        self._posture = mink.PostureTask(self.model, cost=1e-3)
        self._limit = mink.ConfigurationLimit(self.model)
        ball = (self.model.jnt_type == mujoco.mjtJoint.mjJNT_BALL) & (self.model.jnt_limited != 0)
        if self._limit.projection_matrix is None or np.any(ball):  # _velocity builds the hinge and slide rows
            raise ApvlmError("the planner needs limited arm joints and no limited ball joint in the model")
        self._limit_G = np.vstack([self._limit.projection_matrix, -self._limit.projection_matrix])
        self._posture_jacobian = self._posture.cost[:, None] * np.eye(self.model.nv)  # weighted, as mink's
        self._diagonal = np.diag_indices(self.model.nv)
        lo = self.model.jnt_range[:, 0]
        hi = self.model.jnt_range[:, 1]
        self._joint_lo = np.array([lo[self.model.jnt_qposadr.tolist().index(a)] for a in built.qpos_ids])
        self._joint_hi = np.array([hi[self.model.jnt_qposadr.tolist().index(a)] for a in built.qpos_ids])
        self.home_q = self.model.key_qpos[0].copy() if self.model.nkey else np.zeros(self.model.nq)
        robot = np.isin(np.arange(self.model.nbody), sorted(built.robot_bodies))
        self._robot_geom = robot[self.model.geom_bodyid]  # by geom: it belongs to the arm
        self._geom_names = [self._geom_name(g) for g in range(self.model.ngeom)]
        self._apply_fixed(self.home_q)
        self._camera_geom, self._unavoidable_depth = self._camera_rigid_geoms()
        self._kinematics = self._kinematics_digest()
        self._cylinder = self._shoulder_cylinder()

    def _shoulder_cylinder(self) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, float] | None:
        """What proves a camera target out of reach on an arm shaped like the UR's, or None.

        Such an arm (n joints, all hinges) has: the axes of joints 1 and 2 meeting at right
        angles at the shoulder point S; the axes of joints 2 to n-2 parallel; the axes of joints
        n-1 and n meeting at the wrist point W. W is on the last axis, so the camera pose fixes
        it; it is on axis n-1 too, so the last two joints do not move it. Joints 2 to n-2 turn
        about axes parallel to joint 2's, which stays perpendicular to axis 1, so they keep the
        component of W - S along that axis: a constant offset c whatever the configuration, and W
        is never nearer to axis 1 than ``|c|``. A configuration within tolerance of the target
        puts W within ``position_tolerance + orientation_tolerance r`` of where the target puts
        it (r: W's distance from the camera). These relations between the axes hold in every
        configuration when they hold in one (each joint moves the later axes rigidly), so they
        are checked at the home configuration, to 1e-9; 1e-6 m more covers that and rounding.

        Returns:
            Axis 1's point S and unit direction, ``|c|``, W in the camera frame, and the slack
            (the tolerances' reach at W, 1e-6 m included) [m]; None when the arm is not so shaped.
        """
        model, data = self.model, self._data
        joints = [self.model.jnt_qposadr.tolist().index(a) for a in self.built.qpos_ids]
        if len(joints) < 4 or any(model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
            return None
        if self._rigid_root(int(model.site_bodyid[self._site])) != model.jnt_bodyid[joints[-1]]:
            return None  # the camera is not rigid to the last joint's body
        data.qpos[:] = self.home_q
        mujoco.mj_kinematics(model, data)
        anchor, axis = data.xanchor[joints], data.xaxis[joints]

        def meet(i: int, k: int) -> np.ndarray | None:  # where axes i and k cross, if they do
            normal = np.cross(axis[i], axis[k])
            if np.linalg.norm(normal) < 1e-6:
                return None  # parallel
            normal /= np.linalg.norm(normal)
            if abs(np.dot(anchor[k] - anchor[i], normal)) > 1e-9:
                return None  # skew: the distance between the axes
            # the point of axis i on the plane through axis k containing the normal
            plane = np.cross(axis[k], normal)
            return anchor[i] + axis[i] * np.dot(anchor[k] - anchor[i], plane) / np.dot(axis[i], plane)

        shoulder, wrist = meet(0, 1), meet(len(joints) - 2, len(joints) - 1)
        parallel = all(np.linalg.norm(np.cross(axis[1], axis[k])) < 1e-9 for k in range(2, len(joints) - 2))
        if shoulder is None or wrist is None or not parallel or abs(np.dot(axis[0], axis[1])) > 1e-9:
            return None
        offset = abs(float(np.dot(wrist - shoulder, axis[1])))
        R_cam = data.site_xmat[self._site].reshape(3, 3)
        wrist_in_cam = R_cam.T @ (wrist - data.site_xpos[self._site])
        slack = self.position_tolerance + self.orientation_tolerance * float(np.linalg.norm(wrist_in_cam)) + 1e-6
        return shoulder.copy(), axis[0].copy(), offset, wrist_in_cam, slack

    def _out_of_reach(self, T_base_cam: np.ndarray) -> bool:
        """True when :meth:`_shoulder_cylinder` proves that no configuration puts the camera within
        tolerance of ``T_base_cam``, whatever the joint limits: the wrist point W the target
        fixes is nearer to axis 1 than any configuration can bring it, by more than the slack."""
        if self._cylinder is None:
            return False
        shoulder, axis, offset, wrist_in_cam, slack = self._cylinder
        wrist = T_base_cam[:3, :3] @ wrist_in_cam + T_base_cam[:3, 3] - shoulder
        return float(np.linalg.norm(wrist - np.dot(wrist, axis) * axis)) < offset - slack

    def _kinematics_digest(self) -> bytes:
        """A digest of everything an IK solve reads but its seed and target: the arm's bodies, the
        model's joints and degrees of freedom (all of them: the QP limits every limited joint),
        the camera site, and the planner's settings that it uses; not the objects' bodies, which
        IK ignores and a trial's jitter moves."""
        model = self.model
        bodies = np.array(sorted(self.built.robot_bodies))
        settings = (model.nq, model.nv, self._site, self.position_tolerance, self.orientation_tolerance)
        h = hashlib.sha256(repr((settings, sorted(self.built.fixed_qpos.items()))).encode())
        body = ("parentid", "rootid", "pos", "quat", "ipos", "iquat", "mass", "inertia", "jntadr", "jntnum")
        joint = ("type", "qposadr", "dofadr", "bodyid", "pos", "axis", "range", "limited")
        arrays = [getattr(model, f"body_{a}")[bodies] for a in (*body, "dofadr", "dofnum")]
        arrays += [getattr(model, f"jnt_{a}") for a in joint]
        arrays += [getattr(model, f"dof_{a}") for a in ("bodyid", "jntid", "parentid")]
        arrays += [getattr(model, f"site_{a}")[self._site] for a in ("bodyid", "pos", "quat")]
        for array in [*arrays, model.qpos0]:
            h.update(np.ascontiguousarray(array).tobytes())
        return h.digest()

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
        an object at one configuration reaching a camera target so that every configuration
        reaching it (within tolerance) makes them touch too.

        The attached geoms are those of the camera site's body and of the bodies joined to it by
        no arm joint (welded, or moved only by joints held by ``fixed_qpos``: fingers): the target
        fixes their pose. Two configurations within tolerance of the same target move a point of
        them at distance ``r`` from the camera by at most ``2 (position_tolerance +
        orientation_tolerance r)``, and a penetration depth changes by at most that much; 1 mm
        more covers the collision detector's approximations.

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
        return geom, 2.0 * (self.position_tolerance + self.orientation_tolerance * radius) + 1e-3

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

    def within_limits(self, q: np.ndarray) -> bool:
        """True when every arm joint of ``q`` is inside its range."""
        arm = q[self.built.qpos_ids]
        return bool(np.all(arm >= self._joint_lo - 1e-9) and np.all(arm <= self._joint_hi + 1e-9))

    # -- IK -------------------------------------------------------------------------------------

    def _errors(self, q: np.ndarray, T_target: np.ndarray) -> tuple[float, float]:
        T = self.camera_pose(q)
        return float(np.linalg.norm(T[:3, 3] - T_target[:3, 3])), rotation_angle(T[:3, :3], T_target[:3, :3])

    def _solve_from(self, seed: np.ndarray, T_target: np.ndarray, *, iterations: int | None = None) -> np.ndarray:
        """IK from ``seed``: ``iterations`` steps (default :attr:`max_iterations`), fewer once the
        camera is within a fifth of the tolerances; the configuration reached.

        A step depends on the configuration alone, so once a step comes back to a configuration
        already visited (bit for bit), the steps cycle from there (stuck at a joint limit or in a
        local minimum): the configuration the last step would reach is read off the cycle.

        The answer depends on the seed, the target, ``iterations`` and the arm's kinematics alone
        (:meth:`_kinematics_digest`), so a solve made before, by any planner of the process on
        the same arm, is answered from :data:`_SOLVES`.
        """
        n = iterations or self.max_iterations
        key = b"".join(
            (
                self._kinematics,
                seed.tobytes(),
                np.ascontiguousarray(T_target, dtype=float).tobytes(),
                n.to_bytes(4, "little"),
            )
        )
        with _SOLVES_LOCK:
            known = _SOLVES.get(key)
            if known is not None:
                _SOLVES.move_to_end(key)
                return known.copy()
        self._configuration.update(seed.copy())
        self._task.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3(matrix_to_quat(T_target[:3, :3])), T_target[:3, 3])
        )
        self._posture.set_target(seed)
        dt = 0.2
        q = self._configuration.q
        visited = {q.tobytes(): 0}
        path = [q]  # path[i]: the configuration after i steps
        for i in range(1, n + 1):
            self._configuration.integrate_inplace(self._velocity(dt), dt)
            q = self._configuration.q
            if self._converged(T_target):
                break
            first = visited.setdefault(q.tobytes(), i)
            if first != i:  # the steps from ``first`` repeat with period i - first
                q = path[first + (n - first) % (i - first)]
                break
            path.append(q)
        q = self._apply_fixed(q.copy())
        with _SOLVES_LOCK:
            _SOLVES[key] = q.copy()
            while len(_SOLVES) > _SOLVES_SIZE:
                _SOLVES.popitem(last=False)
        return q

    def _velocity(self, dt: float) -> np.ndarray:
        """One IK step's joint velocity: what ``mink.solve_ik(configuration, [task, posture], dt,
        "daqp", damping=1e-4, limits=[limit])`` returns, computed by the same operations in the
        same order (so to the bit), without the glue that made up three quarters of its time
        (its limit check only logs; qpsolvers' problem checks and copies; the constant limit
        matrix and posture Jacobian rebuilt at every step).

        Raises:
            mink.NoSolutionFound: The QP has no solution (as from ``mink.solve_ik``).
        """
        configuration, limit, posture = self._configuration, self._limit, self._posture
        frame_jacobian, frame_error, frame_mu = self._task.compute_qp_residual(configuration)
        posture_error = posture.cost * (-posture.gain * posture.compute_error(configuration))  # _weighted_residual
        posture_mu = posture.lm_damping * float(posture_error @ posture_error)
        W = np.vstack([frame_jacobian, self._posture_jacobian])  # mink's _compute_qp_objective
        H = W.T @ W
        c = -(np.concatenate([frame_error, posture_error]) @ W)
        mu = 0.0
        mu += frame_mu
        mu += posture_mu
        H[self._diagonal] += 1e-4 + mu
        q = configuration.q  # mink's ConfigurationLimit.compute_qp_inequalities
        to_upper, from_lower = np.empty(self.model.nv), np.empty(self.model.nv)
        mujoco.mj_differentiatePos(m=self.model, qvel=to_upper, dt=1.0, qpos1=q, qpos2=limit.upper)
        mujoco.mj_differentiatePos(m=self.model, qvel=from_lower, dt=1.0, qpos1=limit.lower, qpos2=q)
        h = np.hstack([limit.gain * to_upper[limit.indices], limit.gain * from_lower[limit.indices]])
        # qpsolvers' daqp_solve_problem; fresh arrays, as there, in case daqp writes into them
        lower, sense = np.full(len(h), -1e30), np.zeros(len(h), dtype=np.intc)
        x, _, exitflag, _ = daqp.solve(H, c, self._limit_G.copy(), h, lower, sense, primal_start=None)
        if not exitflag > 0:
            raise mink.NoSolutionFound("daqp")
        velocity: np.ndarray = x / dt
        return velocity

    def _converged(self, T_target: np.ndarray) -> bool:
        """The camera at the IK's configuration is within a fifth of the tolerances of ``T_target``
        (read from the kinematics the configuration's last update computed)."""
        data = self._configuration.data
        if not float(np.linalg.norm(data.site_xpos[self._site] - T_target[:3, 3])) < 0.2 * self.position_tolerance:
            return False  # far: the orientation need not be computed
        T = make_transform(data.site_xmat[self._site].reshape(3, 3), data.site_xpos[self._site])  # as camera_pose
        return rotation_angle(T[:3, :3], T_target[:3, :3]) < 0.2 * self.orientation_tolerance

    def solve(self, T_base_cam: np.ndarray, *, q_start: np.ndarray, rng: np.random.Generator | None = None) -> IKResult:
        """A collision-free configuration putting the camera at ``T_base_cam``, or why not.

        Among the seeds that reach the target, the one closest to ``q_start`` in joint space wins.
        Random seeds come from ``rng`` (a fixed default keeps results repeatable). A target proved
        out of reach (:meth:`_out_of_reach`) is refused at once, with ``q_start`` as the best
        configuration (the search it spares would have failed and given its best attempt).
        """
        rng = rng if rng is not None else np.random.default_rng(0)
        if self._out_of_reach(T_base_cam):
            # draw the seeds of the random restarts that an unreachable target runs, as solving
            # them would: rng's later users (the episode's next plans) see the same stream
            rng.uniform(self._joint_lo, self._joint_hi, size=(self.seeds, len(self._joint_lo)))
            q = q_start.copy()
            pe, oe = self._errors(q, T_base_cam)
            return IKResult(False, q, pe, oe, "unreachable")
        best: IKResult | None = None
        reached: list[IKResult] = []
        restarts = 2 + 3 * self.seeds
        for k in range(restarts):
            if k >= 2 + self.seeds and not reached:
                break  # no seed reached the pose at all: unreachable, stop early
            if k < 2:
                seed = (q_start if k == 0 else self.home_q).copy()
            else:  # random restarts; more of them when only colliding solutions were found
                seed = self.home_q.copy()
                seed[self.built.qpos_ids] = rng.uniform(self._joint_lo, self._joint_hi)
            q = self._solve_from(seed, T_base_cam)
            pe, oe = self._errors(q, T_base_cam)
            ok = pe <= self.position_tolerance and oe <= self.orientation_tolerance and self.within_limits(q)
            if ok:
                hits, unavoidable = self._contacts(q)
                result = IKResult(not hits, q, pe, oe, None if not hits else "collision: " + ", ".join(hits[:6]))
                reached.append(result)
                free = [r for r in reached if r.ok]
                if len(free) >= 2:
                    break
                if unavoidable and not free:  # no seed can free the camera: the answer is reached[0]
                    # draw the seeds of the restarts left, as solving them would: rng's later users
                    # (the episode's next plans) see the same stream
                    left = restarts - max(k + 1, 2)
                    rng.uniform(self._joint_lo, self._joint_hi, size=(left, len(self._joint_lo)))
                    break
            elif best is None or pe + 0.1 * oe < best.position_error + 0.1 * best.orientation_error:
                best = IKResult(False, q, pe, oe, "unreachable")
        free = [r for r in reached if r.ok]
        if free:
            return min(free, key=lambda r: float(np.linalg.norm(r.q - q_start)))
        if reached:
            return reached[0]
        assert best is not None
        return best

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
        rng: np.random.Generator | None = None,
        shortest: bool = True,
    ) -> Plan:
        """Check that the camera can go from ``q_start`` to ``T_base_cam``; the path if so.

        With ``shortest=False`` the path is the first collision-free one found, not the one
        with the shorter camera path (``ok`` and ``reason`` are the same): for checks that only
        ask whether a path exists, spared the Cartesian path's IK when the joint line is free.
        """
        ik = self.solve(T_base_cam, q_start=q_start, rng=rng)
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
        None if lost or in collision, found out segment by segment as the IK tracks the line (a
        colliding path stops at its first colliding segment)."""
        T_start = self.camera_pose(q_start)
        distance = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
        angle = rotation_angle(T_start[:3, :3], T_goal[:3, :3])
        n = max(2, int(np.ceil(max(distance / 0.01, angle / np.deg2rad(2.0)))))
        q_start_rot = mink.SO3.from_matrix(T_start[:3, :3])
        delta = (q_start_rot.inverse() @ mink.SO3.from_matrix(T_goal[:3, :3])).log()
        path, segments = [q_start], []
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            R = (q_start_rot @ mink.SO3.exp(s * delta)).as_matrix()
            T = make_transform(R, (1 - s) * T_start[:3, 3] + s * T_goal[:3, 3])
            q = self._solve_from(path[-1], T, iterations=20 if s < 1.0 else self.max_iterations)
            pe, oe = self._errors(q, T)
            if pe > 10 * self.position_tolerance or oe > 10 * self.orientation_tolerance or not self.within_limits(q):
                return None
            if np.max(np.abs(q - path[-1])) > 0.3:  # a jump: IK switched branches mid-way
                return None
            segment = self._segment(path[-1], q)[:-1]
            if self._first_collision(segment):
                return None
            path.append(q)
            segments.append(segment)
        pe, oe = self._errors(path[-1], T_goal)
        if pe > self.position_tolerance or oe > self.orientation_tolerance or self.contacts(path[-1]):
            return None
        return np.vstack([*segments, path[-1][None]])
