"""Closed-form inverse kinematics of the wrist camera for the two arm shapes apvlm ships.

An arm is read off its compiled MuJoCo model as a :class:`Chain`: each hinge's axis and a point
of it with every arm joint at its reference angle (MuJoCo's ``qpos0``), and the camera's pose
there. The camera pose at ``q`` is then the product of the joints' rotations about those fixed
axes, applied to that reference pose (the product of exponentials), which :func:`arm_ik`
checks against ``mj_kinematics`` before it hands out a solver.

- :class:`URIK`, the Universal Robots shape (six hinges; axes 1 and 2 meeting at the shoulder;
  axes 2, 3 and 4 parallel; axes 5 and 6 meeting at the wrist point W): the camera pose fixes W
  and axis 6. Joints 2-4 keep the component of W - shoulder along their common axis, which fixes
  joint 1 (two roots); the angle between that axis and axis 6 fixes joint 5 (two roots); joint 6
  follows; joints 2-4 are then a planar two-link arm (two roots for joint 3). Up to 8 solutions.
- :class:`FrankaIK`, the Franka shape (seven hinges; axes 1, 2 and 3 meeting at the shoulder S;
  axes 5 and 6 meeting at the wrist point W): the redundancy is parametrised by joint 7, sampled
  on a fixed grid. For each sample the pose of link 6 is fixed, so are W and axis 6; ``|W - S|``
  fixes joint 4 (two roots); the swivel of the arm's plane about S-W must put axis 5 at its fixed
  angle to axis 6 (two roots); the shoulder's three joints then have two solutions; joints 5 and
  6 follow. Up to 8 solutions per sample (about 4 in the joint limits).

Each solver returns every solution within the joint limits, each angle in its representation (of
those 2 pi apart within the limits) nearest a reference configuration, and whose camera pose is
the target's to :data:`ACCURACY` (a check that drops what rounding makes of near-singular
branches). Nothing here looks at contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from apvlm.core.errors import ApvlmError

__all__ = ["ACCURACY", "FRANKA_Q7_STEP", "FRANKA_TRACK_WINDOW", "Chain", "FrankaIK", "URIK", "arm_ik"]

ACCURACY = 1e-7
"""A solution's camera may miss the target by this much in position [m] and orientation [rad];
the closed forms' rounding is about 1e-12."""

FRANKA_Q7_STEP = np.deg2rad(1.0)
"""The step of :class:`FrankaIK`'s joint-7 grid [rad]: a target reachable only within a window of
joint 7 narrower than this (touching a joint limit or a singular branch) may be missed."""

FRANKA_TRACK_WINDOW = np.deg2rad(5.0)
"""How far from where it is :meth:`FrankaIK.track` looks for joint 7 [rad]: tracking a path
with joint 7 held loses it where the other six reach a limit, a few centimetres on."""

_MODEL_CHECK = 1e-9
"""How closely the chain's camera pose must match MuJoCo's [m, and rotation matrix entries]."""


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", u, v)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u x v`` of (..., 3) arrays, broadcast (numpy's ``cross`` costs several times more on small arrays)."""
    u, v = np.asarray(u), np.asarray(v)
    return np.stack(
        [
            u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
            u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
            u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0],
        ],
        axis=-1,
    )


def _skew(axis: np.ndarray) -> np.ndarray:
    """The cross-product matrix (3, 3) of ``axis`` (3,): ``_skew(a) @ v == a x v``."""
    return np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])


def _rotate(axis: np.ndarray, v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``v`` (..., 3) turned by ``angle`` (...) [rad] about the unit ``axis`` (3,) or (..., 3) (Rodrigues)."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    return v * c + _cross(axis, v) * s + axis * (_dot(axis, v)[..., None] * (1.0 - c))


def _rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` (...) [rad] about the unit ``axis`` (3,) or (..., 3)."""
    c, s = np.cos(angle), np.sin(angle)
    if np.ndim(axis) == 1:  # one axis for all: R = I + s K + (1 - c) K^2, K its cross-product matrix
        K = _skew(axis)
        return np.eye(3) + s[..., None, None] * K + (1.0 - c)[..., None, None] * (K @ K)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    C = 1.0 - c
    R = np.empty(np.shape(angle) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
    return R


def _then(R: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``R @ Rot(axis, angle)`` for rotations ``R`` (N, 3, 3) and one unit ``axis`` (3,), as
    ``R + s R K + (1 - c) R K^2`` (K: the axis' cross-product matrix): two products with a
    constant 3x3 matrix instead of a batch of 3x3 products."""
    K = _skew(axis)
    flat = np.ascontiguousarray(R).reshape(-1, 3)
    s, c = np.sin(angle)[:, None, None], 1.0 - np.cos(angle)[:, None, None]
    return R + s * (flat @ K).reshape(R.shape) + c * (flat @ (K @ K)).reshape(R.shape)


def _angle(axis: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The angle [rad] about the unit ``axis`` turning ``u``'s projection on its normal plane to ``v``'s."""
    return np.arctan2(_dot(axis, _cross(u, v)), _dot(u, v) - _dot(axis, u) * _dot(axis, v))


def _roots(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both x with ``A cos x + B sin x = C``: (N, 2) [rad], and (N, 2) whether they exist."""
    r = np.hypot(A, B)
    ratio = np.divide(C, r, out=np.full(np.shape(r), np.inf), where=r > 1e-12)
    ok = np.abs(ratio) <= 1.0 + 1e-12  # a tangent target, rounded either way, keeps its root
    base, half = np.arctan2(B, A), np.arccos(np.clip(ratio, -1.0, 1.0))
    return np.stack([base + half, base - half], axis=-1), np.stack([ok, ok], axis=-1)


def _branch(roots: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the next stage (the existing roots of (N, 2)): the row of the previous stage
    each comes from, and its root."""
    rows = np.repeat(np.arange(len(roots)), 2)[ok.ravel()]
    return rows, roots.ravel()[ok.ravel()]


def _meet(p1: np.ndarray, a1: np.ndarray, p2: np.ndarray, a2: np.ndarray) -> np.ndarray | None:
    """Where the lines through ``p1`` along ``a1`` and ``p2`` along ``a2`` cross; None when they are
    parallel or pass further than 1e-9 m apart."""
    normal = _cross(a1, a2)
    if np.linalg.norm(normal) < 1e-6:
        return None
    normal /= np.linalg.norm(normal)
    if abs(float(np.dot(p2 - p1, normal))) > _MODEL_CHECK:
        return None
    plane = _cross(a2, normal)  # the plane through line 2 containing the normal
    return p1 + a1 * np.dot(p2 - p1, plane) / np.dot(a1, plane)


@dataclass(frozen=True)
class Chain:
    """An arm's hinges and camera at the reference configuration (every arm joint at its ``qpos0``).

    Attributes:
        name: The arm, for messages.
        points: (n, 3) a point of each joint's axis (MuJoCo's anchor) [m], world frame.
        axes: (n, 3) each joint's unit axis.
        zero: (n,) the joint angles of the reference configuration [rad].
        R_cam: (3, 3) the camera's orientation at the reference configuration.
        t_cam: (3,) the camera's position there [m].
        lower, upper: (n,) the joint limits [rad].
    """

    name: str
    points: np.ndarray
    axes: np.ndarray
    zero: np.ndarray
    R_cam: np.ndarray
    t_cam: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The camera's orientations (N, 3, 3) and positions (N, 3) [m] at configurations ``q`` (N, n)."""
        q = np.atleast_2d(q) - self.zero
        R = np.broadcast_to(np.eye(3), (len(q), 3, 3))
        t = np.zeros((len(q), 3))
        for axis, point, angle in zip(self.axes, self.points, q.T, strict=True):
            # about the axis through ``point``: t += R (point - Rot point), Rot = I + s K + (1 - c) K^2
            K = _skew(axis)
            s, c = np.sin(angle)[:, None], 1.0 - np.cos(angle)[:, None]
            t = t - s * (R @ (K @ point)) - c * (R @ (K @ K @ point))
            R = _then(R, axis, angle)
        return R @ self.R_cam, t + R @ self.t_cam

    def admissible(self, joint: int, angle: np.ndarray) -> np.ndarray:
        """Whether joint ``joint`` at ``angle`` [rad, from the reference configuration] (N,) has a
        representation within its limits (the closed forms drop the others early)."""
        base = np.mod(angle + self.zero[joint] + np.pi, 2.0 * np.pi) - np.pi
        options = base[:, None] + 2.0 * np.pi * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
        lower, upper = self.lower[joint] - 1e-12, self.upper[joint] + 1e-12
        return np.any((options >= lower) & (options <= upper), axis=1)

    def represent(self, q: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each joint value of ``q`` (N, n) [rad] in its representation (of those 2 pi apart)
        within the limits nearest ``reference`` ((n,) or (N, n)); the rows with a joint that has
        none dropped. Returns the rows kept (M, n) and which they are (N,)."""
        base = np.mod(q + np.pi, 2.0 * np.pi) - np.pi  # in [-pi, pi)
        options = base[..., None] + 2.0 * np.pi * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
        inside = (options >= self.lower[:, None] - 1e-12) & (options <= self.upper[:, None] + 1e-12)
        distance = np.where(inside, np.abs(options - np.asarray(reference)[..., None]), np.inf)
        pick = np.argmin(distance, axis=-1)
        kept = np.all(np.isfinite(np.min(distance, axis=-1)), axis=1)
        return np.take_along_axis(options, pick[..., None], axis=-1)[kept, :, 0], kept

    def finish(
        self, angles: np.ndarray, reference: np.ndarray, R: np.ndarray, t: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The solutions of a closed form's joint angles (N, n) [rad, from the reference
        configuration] for targets (``R`` (K, 3, 3), ``t`` (K, 3)), row i for target ``target[i]``:
        each angle in its representation within the limits nearest ``reference`` (n,), without
        the rows with a joint outside its limits or whose camera misses its target by more than
        :data:`ACCURACY`. Returns the solutions (M, n) and the target of each (M,)."""
        q, kept = self.represent(angles + self.zero, reference)
        target = target[kept]
        R_q, t_q = self.pose(q)
        miss = np.linalg.norm(t_q - t[target], axis=1), np.linalg.norm(R_q - R[target], axis=(1, 2))
        hit = (miss[0] <= ACCURACY) & (miss[1] <= ACCURACY)
        return q[hit], target[hit]


def _chain(model: mujoco.MjModel, qpos: np.ndarray, joints: list[int], site: int, name: str) -> Chain:
    """The :class:`Chain` of the hinges ``joints`` (base to tip) carrying the camera ``site``, the
    model's other joints at ``qpos``."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    adr = model.jnt_qposadr[joints]
    data.qpos[adr] = model.qpos0[adr]
    mujoco.mj_kinematics(model, data)
    return Chain(
        name=name,
        points=data.xanchor[joints].copy(),
        axes=data.xaxis[joints] / np.linalg.norm(data.xaxis[joints], axis=1, keepdims=True),
        zero=model.qpos0[adr].copy(),
        R_cam=data.site_xmat[site].reshape(3, 3).copy(),
        t_cam=data.site_xpos[site].copy(),
        lower=model.jnt_range[joints, 0].copy(),
        upper=model.jnt_range[joints, 1].copy(),
    )


def _check_chain(model: mujoco.MjModel, qpos: np.ndarray, joints: list[int], site: int, chain: Chain) -> None:
    """Raise unless the chain's camera pose is MuJoCo's at a few fixed random configurations."""
    data = mujoco.MjData(model)
    adr = model.jnt_qposadr[joints]
    rng = np.random.default_rng(0)
    for q in rng.uniform(chain.lower, chain.upper, size=(5, len(joints))):
        data.qpos[:] = qpos
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        R, t = chain.pose(q)
        position = float(np.linalg.norm(t[0] - data.site_xpos[site]))
        rotation = float(np.max(np.abs(R[0] - data.site_xmat[site].reshape(3, 3))))
        if not (position <= _MODEL_CHECK and rotation <= _MODEL_CHECK):
            raise ApvlmError(
                f"the {chain.name} arm's camera does not move as a chain of its hinges "
                f"(off by {position:.2g} m, {rotation:.2g} at q={np.round(q, 3).tolist()}): "
                "the camera must be rigid to the last arm joint's body"
            )


class URIK:
    """The closed form of the Universal Robots shape (see the module docs).

    Args:
        chain: The arm (checked to have the shape).

    Raises:
        ApvlmError: The arm is not of this shape.
    """

    def __init__(self, chain: Chain) -> None:
        p, a = chain.points, chain.axes
        shoulder = _meet(p[0], a[0], p[1], a[1]) if len(a) == 6 else None
        wrist = _meet(p[4], a[4], p[5], a[5]) if len(a) == 6 else None
        parallel = len(a) == 6 and all(np.linalg.norm(_cross(a[1], a[k])) < _MODEL_CHECK for k in (2, 3))
        square = len(a) == 6 and abs(np.dot(a[0], a[1])) < _MODEL_CHECK
        if shoulder is None or wrist is None or not parallel or not square:
            raise ApvlmError(f"the {chain.name} arm is not of the UR shape (see apvlm.world.sim.analytic_ik)")
        self.chain = chain
        self._shoulder = shoulder
        self._sign = np.sign(a[1:4] @ a[1])  # joints 2-4 turn by these times their angle about a[1]
        self._offset = float(np.dot(a[1], wrist - shoulder))  # along the parallel axes, constant
        self._wrist_in_cam = chain.R_cam.T @ (wrist - chain.t_cam)
        self._axis6_in_cam = chain.R_cam.T @ a[5]

    def solve(self, T: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Every configuration (M, 6) within the limits putting the camera at ``T`` (4, 4),
        nearest ``reference`` (6,) where a joint's range holds two representations."""
        return self.solve_targets(T[None], reference)[0]

    def track(self, Ts: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The solutions to track a path of targets ``Ts`` (K, 4, 4) from ``previous`` (6,) with:
        all of them (:meth:`solve_targets`)."""
        return self.solve_targets(Ts, previous)

    def solve_targets(self, Ts: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` for several targets ``Ts`` (K, 4, 4) at once: the solutions (M, 6) and
        the target of each (M,)."""
        c = self.chain
        p, a = c.points, c.axes
        a1, u, a5, a6 = a[0], a[1], a[4], a[5]  # u: the common axis of joints 2-4 (their sign: _sign)
        R_T, t_T = Ts[:, :3, :3], Ts[:, :3, 3]
        wrist, axis6 = R_T @ self._wrist_in_cam + t_T, R_T @ self._axis6_in_cam
        # joint 1: u(q1) . (W - S) = offset
        P = wrist - self._shoulder
        along = np.dot(a1, u) * (P @ a1)
        roots, ok = _roots(P @ u - along, P @ _cross(a1, u), self._offset - along)
        target, q1 = _branch(roots, ok)
        if not len(q1):  # the wrist nearer to axis 1 than the offset: no solution
            return np.empty((0, 6)), np.empty(0, dtype=int)
        u1 = _rotate(a1, u, q1)
        # joint 5: u(q1) . axis6 = u . Rot(a5, q5) a6
        k = np.dot(a5, a6) * np.dot(a5, u)
        n = len(q1)
        roots, ok = _roots(
            np.full(n, np.dot(u, a6) - k), np.full(n, np.dot(u, _cross(a5, a6))), _dot(u1, axis6[target]) - k
        )
        rows, q5 = _branch(roots, ok)
        target, q1, u1 = target[rows], q1[rows], u1[rows]
        # joint 6: Rot(a6, q6) (R_cam R_T^T u(q1)) = Rot(a5, -q5) u
        R_TM = R_T[target] @ c.R_cam.T  # T M^-1's rotation
        v = np.einsum("nji,nj->ni", R_TM, u1)
        q6 = _angle(a6, v, _rotate(a5, u, -q5))
        # joints 2-4 give G = E1^-1 T M^-1 E6^-1 E5^-1: its rotation about u, and where it puts axis 4
        R_G = _then(_then(_rotation(a1, -q1) @ R_TM, a6, -q6), a5, -q5)
        x = _cross(u, a1)
        theta = _angle(u, x, R_G @ x)
        point = p[4] + _rotate(a5, p[3] - p[4], -q5)
        point = p[5] + _rotate(a6, point - p[5], -q6)
        point = np.einsum("nij,nj->ni", R_TM, point - c.t_cam) + t_T[target]
        point = p[0] + _rotate(a1, point - p[0], -q1)

        def flat(w: np.ndarray) -> np.ndarray:  # the projection on the plane normal to u
            return w - (w @ u)[..., None] * u

        e, f, d = flat(p[2] - p[1]), flat(p[3] - p[2]), flat(point - p[1])
        n = len(q1)
        roots, ok = _roots(
            np.full(n, 2.0 * np.dot(e, f)), np.full(n, 2.0 * np.dot(e, _cross(u, f))), _dot(d, d) - e @ e - f @ f
        )
        rows, phi3 = _branch(roots, ok)
        phi2 = _angle(u, e + _rotate(u, f, phi3), d[rows])
        phi4 = theta[rows] - phi2 - phi3
        s = self._sign
        angles = np.column_stack([q1[rows], s[0] * phi2, s[1] * phi3, s[2] * phi4, q5[rows], q6[rows]])
        return c.finish(angles, reference, R_T, t_T, target[rows])


class FrankaIK:
    """The closed form of the Franka shape, joint 7 sampled (see the module docs).

    Args:
        chain: The arm (checked to have the shape).
        q7_step: The step of the joint-7 grid [rad] (:data:`FRANKA_Q7_STEP`).

    Raises:
        ApvlmError: The arm is not of this shape.
    """

    def __init__(self, chain: Chain, *, q7_step: float = FRANKA_Q7_STEP) -> None:
        p, a = chain.points, chain.axes
        shoulder = _meet(p[0], a[0], p[1], a[1]) if len(a) == 7 else None
        wrist = _meet(p[4], a[4], p[5], a[5]) if len(a) == 7 else None
        on_axis3 = shoulder is not None and np.linalg.norm(_cross(shoulder - p[2], a[2])) <= _MODEL_CHECK
        square = len(a) == 7 and abs(np.dot(a[0], a[1])) < _MODEL_CHECK and abs(np.dot(a[1], a[2])) < _MODEL_CHECK
        if shoulder is None or wrist is None or not on_axis3 or not square:
            raise ApvlmError(f"the {chain.name} arm is not of the Franka shape (see apvlm.world.sim.analytic_ik)")
        self.chain = chain
        self._shoulder, self._wrist = shoulder, wrist
        steps = int(np.ceil((chain.upper[6] - chain.lower[6]) / q7_step))
        self.q7_grid = np.linspace(chain.lower[6], chain.upper[6], steps + 1)
        """The joint-7 samples [rad]: the range in equal steps of at most ``q7_step``."""
        half = int(np.ceil(FRANKA_TRACK_WINDOW / q7_step))
        self._window = q7_step * np.arange(-half, half + 1)  # around joint 7 where it is (track)

    def solve(self, T: np.ndarray, reference: np.ndarray, *, q7: np.ndarray | None = None) -> np.ndarray:
        """Every configuration (M, 7) within the limits putting the camera at ``T`` (4, 4) with
        joint 7 at one of ``q7`` [rad] (default :attr:`q7_grid` and ``reference``'s)."""
        q7 = np.append(self.q7_grid, reference[6]) if q7 is None else np.asarray(q7, dtype=float)
        return self.solve_targets(T[None], reference, q7[None])[0]

    def track(self, Ts: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The solutions to track a path of targets ``Ts`` (K, 4, 4) from ``previous`` (7,) with:
        joint 7 within :data:`FRANKA_TRACK_WINDOW` of where it is, on the grid's step around it."""
        c = self.chain
        q7 = np.clip(previous[6] + self._window, c.lower[6], c.upper[6])
        return self.solve_targets(Ts, previous, np.broadcast_to(q7, (len(Ts), len(q7))))

    def solve_targets(self, Ts: np.ndarray, reference: np.ndarray, q7: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` for several targets ``Ts`` (K, 4, 4), target k with joint 7 at each of
        ``q7[k]`` (K, S) [rad]: the solutions (M, 7) and the target of each (M,)."""
        c = self.chain
        p, a = c.points, c.axes
        S = self._shoulder
        R_T, t_T = Ts[:, :3, :3], Ts[:, :3, 3]
        target = np.repeat(np.arange(len(Ts)), q7.shape[1])
        q7 = q7.ravel() - c.zero[6]
        # link 6's pose H = T M^-1 E7^-1: the wrist point W and axis 6
        R_TM = R_T[target] @ c.R_cam.T
        R_H = _then(R_TM, a[6], -q7)
        wrist = p[6] + _rotate(a[6], self._wrist - p[6], -q7)
        wrist = np.einsum("nij,nj->ni", R_TM, wrist - c.t_cam) + t_T[target]
        axis6 = R_H @ a[5]
        # joint 4: |E4 W0 - S| = |W - S|
        h, r, a4 = p[3] - S, self._wrist - p[3], a[3]
        k = np.dot(a4, h) * np.dot(a4, r)
        n = len(q7)
        roots, ok = _roots(
            np.full(n, 2.0 * (np.dot(h, r) - k)),
            np.full(n, 2.0 * np.dot(h, _cross(a4, r))),
            _dot(wrist - S, wrist - S) - np.dot(h, h) - np.dot(r, r) - 2.0 * k,
        )
        rows, q4 = _branch(roots, ok)
        keep = c.admissible(3, q4)
        rows, q4 = rows[keep], q4[keep]
        if not len(rows):  # the wrist out of the elbow's reach (at every sample): no solution
            return np.empty((0, 7)), np.empty(0, dtype=int)
        target, q7, R_H, wrist, axis6 = target[rows], q7[rows], R_H[rows], wrist[rows], axis6[rows]
        elbow_wrist = p[3] + _rotate(a4, r, q4)  # E4 W0
        b5 = _rotate(a4, a[4], q4)
        # the shoulder's rotation: the least one turning E4 W0 - S to W - S, then a swivel about W - S
        m = elbow_wrist - S
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        w = wrist - S
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        cross, cosine = _cross(m, w), _dot(m, w)
        K = np.zeros((len(m), 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -cross[:, 2], cross[:, 1], -cross[:, 0]
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = cross[:, 2], -cross[:, 1], cross[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):  # opposite directions: dropped below
            R_ref = np.eye(3) + K + (K @ K) / (1.0 + cosine)[:, None, None]
        # the swivel phi: Rot(w, phi) R_ref b5 keeps axis 5's angle to axis 6
        b = np.einsum("nij,nj->ni", R_ref, b5)
        wb, wa = _dot(w, b), _dot(w, axis6)
        roots, ok = _roots(_dot(b, axis6) - wb * wa, _dot(_cross(w, b), axis6), np.dot(a[4], a[5]) - wb * wa)
        rows, phi = _branch(roots, ok & (cosine > -1.0 + 1e-9)[:, None])
        target, q7, q4, R_H, axis6 = target[rows], q7[rows], q4[rows], R_H[rows], axis6[rows]
        R123 = _rotation(w[rows], phi) @ R_ref[rows]
        # joints 5 and 6 (before the shoulder's two solutions, which share them): axis 6 turned
        # about axis 5 to its place, then link 6's rotation about axis 6
        R1234 = _then(R123, a4, q4)
        q5 = _angle(R1234 @ a[4], R1234 @ a[5], axis6)
        R6 = np.swapaxes(_then(R1234, a[4], q5), 1, 2) @ R_H
        x6 = _cross(a[5], a[4])
        q6 = _angle(a[5], x6, R6 @ x6)
        keep = c.admissible(4, q5) & c.admissible(5, q6)
        if not np.any(keep):  # the wrist's joints out of their limits: no solution
            return np.empty((0, 7)), np.empty(0, dtype=int)
        target, q7, q4, q5, q6, R123 = target[keep], q7[keep], q4[keep], q5[keep], q6[keep], R123[keep]
        # joints 1-3: R123 = Rot(a1, q1) Rot(a2, q2) Rot(a3, q3)
        a1, a2, a3 = a[0], a[1], a[2]
        v = R123 @ a3
        k = np.dot(a2, a1) * np.dot(a2, a3)
        n = len(v)
        roots, ok = _roots(np.full(n, np.dot(a1, a3) - k), np.full(n, np.dot(a1, _cross(a2, a3))), v @ a1 - k)
        rows, q2 = _branch(roots, ok)
        keep = c.admissible(1, q2)
        rows, q2 = rows[keep], q2[keep]
        R123, v = R123[rows], v[rows]
        q1 = _angle(a1, _rotate(a2, a3, q2), v)
        R12 = _then(_rotation(a1, q1), a2, q2)
        x3 = _cross(a3, a2)
        q3 = _angle(a3, x3, np.einsum("nji,nj->ni", R12, R123 @ x3))
        keep = c.admissible(0, q1) & c.admissible(2, q3)
        rows, q1, q2, q3 = rows[keep], q1[keep], q2[keep], q3[keep]
        target, q4, q5, q6, q7 = target[rows], q4[rows], q5[rows], q6[rows], q7[rows]
        angles = np.column_stack([q1, q2, q3, q4, q5, q6, q7])
        return c.finish(angles, reference, R_T, t_T, target)


def arm_ik(model: mujoco.MjModel, qpos: np.ndarray, qpos_ids: np.ndarray, site: int, name: str) -> URIK | FrankaIK:
    """The closed form of an arm, its kinematics checked against MuJoCo's.

    Args:
        model: The compiled model.
        qpos: (nq,) a configuration holding the joints that are not the arm's (fingers, objects).
        qpos_ids: The arm joints' qpos addresses, base to tip.
        site: The camera site's id.
        name: The arm, for messages.

    Raises:
        ApvlmError: An arm joint is not a hinge, the camera does not move as a chain of the arm's
            hinges, or the arm is of neither shape.
    """
    joints = [int(np.flatnonzero(model.jnt_qposadr == adr)[0]) for adr in qpos_ids]
    if any(model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or not model.jnt_limited[j] for j in joints):
        raise ApvlmError(f"the {name} arm's joints must all be limited hinges for its closed-form IK")
    chain = _chain(model, qpos, joints, site, name)
    _check_chain(model, qpos, joints, site, chain)
    if len(joints) == 6:
        return URIK(chain)
    if len(joints) == 7:
        return FrankaIK(chain)
    raise ApvlmError(f"the {name} arm has {len(joints)} joints: closed-form IK knows arms of 6 (UR) and 7 (Franka)")
