"""The simulated world: one scene, one arm with a wrist camera, and the simulator's ground truth.

The arm is moved kinematically along checked joint paths (no dynamics: the paper's robots move
between viewpoints and stop before each image). Every episode starts with the camera at the home
view, position (-0.1, 0.3, 0.8) looking straight down, as in the paper.

It is both a :class:`~apvlm.world.World` (what the agent drives) and a
:class:`~apvlm.world.ground_truth.GroundTruth` (what the oracle, the metrics and the baselines
read): the pixel count of each object in segmentation renders, the placed objects and the
scene's goal view. A target counts as *identifiable* from a view when at least
``answerable_fraction`` of the image's pixels (0.5 %, 1536 px at 640 x 480) show it; the n
objects a count query counts, when each of them covers at least 1 / n of that
(:meth:`SimWorld.target_pixels`).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.geometry import euler_xyz_to_matrix, make_transform, path_length
from apvlm.core.scene import Scene
from apvlm.perception.camera import Intrinsics
from apvlm.perception.marker_layout import MarkerLayout, default_layout
from apvlm.world.ground_truth import ObjectPose
from apvlm.world.protocol import HOME_POSITION, Motion, Observation, PlanCheck, WorkspaceBounds, home_pose
from apvlm.world.sim.builder import TABLE, BuiltModel, TableTop
from apvlm.world.sim.model_cache import cached_model
from apvlm.world.sim.models import resolve_model
from apvlm.world.sim.motion import MotionPlanner, Plan
from apvlm.world.sim.placement import Placement, place_scene
from apvlm.world.sim.pool import POOL, Pooled, model_kind
from apvlm.world.sim.render import SceneRenderer
from apvlm.world.sim.robots import CameraConfig, robot_spec, with_mount

__all__ = ["SimWorld"]

_APPROACHES: OrderedDict[str, np.ndarray] = OrderedDict()
"""The approach paths this process planned, by trial and the arm's ready and home configurations."""
_APPROACHES_SIZE = 32


class SimWorld:
    """A MuJoCo world for one trial of one scene.

    Args:
        scene: The validated scene.
        robot: ``"panda"``, ``"fr3"``, ``"ur5e"`` or ``"ur5"`` (:data:`~apvlm.world.sim.robots.ROBOTS`).
        seed: Trial seed for the scene's jitter; ``None`` gives the nominal layout.
        camera: The wrist camera configuration.
        markers: The marker layout on the table.
        robot_mjcf: A user's own MJCF for the robot (default: the packaged Menagerie model).
        answerable_fraction: Fraction of the image the target must cover to be identifiable.
        bounds: Where the camera may go.
        home_position: Camera position of the home view [m].

    Attributes:
        q_ready: (nq,) the robot model's ready configuration (its first keyframe, the Menagerie
            models' ``home`` keyframe), where :meth:`approach_path` starts.
    """

    def __init__(
        self,
        scene: Scene,
        robot: str = "panda",
        *,
        seed: int | None = None,
        camera: CameraConfig = CameraConfig(),
        markers: MarkerLayout | None = None,
        robot_mjcf: str | None = None,
        answerable_fraction: float = 0.005,
        bounds: WorkspaceBounds = WorkspaceBounds(),
        home_position: tuple[float, float, float] = HOME_POSITION,
    ) -> None:
        if not 0.0 < answerable_fraction < 1.0:
            raise ConfigError(f"answerable_fraction must lie in (0, 1), got {answerable_fraction}")
        self.scene = scene
        self.robot = robot_spec(robot)
        self.seed = seed
        self.camera = with_mount(camera, self.robot)
        self.markers = markers if markers is not None else default_layout()
        self.answerable_fraction = answerable_fraction
        self.bounds = bounds
        self.intrinsics = Intrinsics.from_fovy(width=camera.width, height=camera.height, fovy_deg=camera.fovy_deg)
        self._robot_mjcf = robot_mjcf
        self.placement: Placement = place_scene(scene, np.random.default_rng(seed) if seed is not None else None)
        mjcf = resolve_model(self.robot.model or robot, mjcf=robot_mjcf)
        self._kind = model_kind(scene, self.robot, mjcf, camera=self.camera, markers=self.markers)
        pooled = POOL.take(self._kind)
        if pooled is None:
            built = cached_model(
                mjcf, self.robot, self.placement, camera=self.camera, markers=self.markers, kind=self._kind
            )
            renderer = SceneRenderer(
                built.model, width=camera.width, height=camera.height, supersample=camera.supersample
            )
            pooled = Pooled(built, renderer)
        else:
            pooled.place(self.placement)
        self._pooled: Pooled | None = pooled
        self.built: BuiltModel = pooled.built
        self.model = self.built.model
        self.data = mujoco.MjData(self.model)
        self.planner = MotionPlanner(self.built, arm=self.robot.name)
        self.renderer = pooled.renderer
        self._lookahead = pooled.lookahead  # by downscale, built on first use
        self.T_base_home = home_pose(home_position)
        self.q_ready = self.planner.home_q.copy()  # the model's first keyframe (Menagerie's "home")
        self._approach: np.ndarray | None = None
        home = self.planner.solve(self.T_base_home, q_start=self.planner.home_q)
        if not home.ok:
            self.close()
            raise ConfigError(
                f"the home view {home_position} is not reachable by {robot} ({home.reason}); "
                "check the camera mount and the home position"
            )
        self.planner.home_q = home.q
        self._set_q(home.q)

    # -- state ----------------------------------------------------------------------------------

    def _set_q(self, q: np.ndarray) -> None:
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        """Current joint configuration (nq,) [rad]."""
        return self.data.qpos.copy()

    @property
    def arm_joints(self) -> np.ndarray:
        """The arm's joints now (dof,) [rad], in :attr:`RobotSpec.joints` order (what a real arm reports)."""
        return self.data.qpos[self.built.qpos_ids].copy()

    def set_arm_joints(self, q_arm: np.ndarray) -> None:
        """Put the arm at joints ``q_arm`` (dof,) [rad] (the other joints stay); as a twin follows a real arm."""
        q_arm = np.asarray(q_arm, dtype=float)
        if q_arm.shape != (len(self.built.qpos_ids),):
            raise ConfigError(f"{self.robot.name} has {len(self.built.qpos_ids)} arm joints, got {q_arm.shape}")
        q = self.data.qpos.copy()
        q[self.built.qpos_ids] = q_arm
        self._set_q(q)

    @property
    def T_flange_cam(self) -> np.ndarray:
        """The camera's mount (4, 4): the camera pose (OpenCV axes) in the robot's flange frame."""
        euler_deg, pos = self.camera.mount_euler_deg, self.camera.mount_pos
        assert euler_deg is not None and pos is not None  # filled in by with_mount
        return make_transform(euler_xyz_to_matrix(np.deg2rad(euler_deg)), np.asarray(pos, dtype=float))

    @property
    def T_base_flange(self) -> np.ndarray:
        """Current flange pose (4, 4) of the robot model, base frame: its flange site, or its flange body."""
        spec = self.robot
        if spec.flange_site is not None:
            site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, spec.flange_site)
            return make_transform(self.data.site_xmat[site].reshape(3, 3), self.data.site_xpos[site])
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, spec.flange_body)
        return make_transform(self.data.xmat[body].reshape(3, 3), self.data.xpos[body])

    def flange_pose(self) -> np.ndarray:
        """:attr:`T_base_flange`, as a real world reads it from its arm (what hand-eye calibration records)."""
        return self.T_base_flange

    @property
    def T_base_cam(self) -> np.ndarray:
        """Current camera pose (4, 4), OpenCV axes."""
        return self.planner.camera_pose(self.data.qpos)

    @property
    def T_base_goal(self) -> np.ndarray:
        """The scene's goal view for this trial (4, 4), OpenCV axes."""
        return self.placement.T_base_goal

    @property
    def trial_key(self) -> str:
        """Names this trial's ground truth: equal for two worlds of the same scene file, robot,
        camera, markers, bounds, home view and object placement (the seed's jitter)."""
        h = hashlib.sha256()
        parts = (
            self.scene.model_dump_json(),
            self.robot.name,
            str(self._robot_mjcf),
            repr(self.camera),
            repr(self.markers),
            repr(self.bounds),
            repr(self.answerable_fraction),
        )
        for part in parts:
            h.update(part.encode() + b"\0")
        h.update(np.round(self.T_base_home, 9).tobytes())
        for o in self.placement.objects:
            h.update(np.round(o.T_base_obj, 9).tobytes())
        return h.hexdigest()[:16]

    def close(self) -> None:
        """Hand the model and the renderers to the process's pool (:mod:`~apvlm.world.sim.pool`),
        for the next world of this scene; the world is not to be used after."""
        if self._pooled is not None:
            POOL.give_back(self._kind, self._pooled)
            self._pooled = None

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- sensing --------------------------------------------------------------------------------

    def observe(self, *, depth: bool = False) -> Observation:
        """RGB (and, when asked, depth) from the wrist camera at the current configuration."""
        return Observation(
            rgb=self.renderer.rgb(self.data),
            depth=self.renderer.depth(self.data) if depth else None,
            T_base_cam=self.T_base_cam,
            intrinsics=self.intrinsics,
            q=self.q,
        )

    def render_view(self, T_base_cam: np.ndarray, *, depth: bool = False) -> Observation:
        """What a free camera with the wrist camera's intrinsics sees from ``T_base_cam``.

        For fixed baseline cameras and look-ahead; the arm does not move (and may be in view).
        """
        return Observation(
            rgb=self.renderer.rgb(self.data, T_base_cam),
            depth=self.renderer.depth(self.data, T_base_cam) if depth else None,
            T_base_cam=np.array(T_base_cam, dtype=float),
            intrinsics=self.intrinsics,
            q=self.q,
        )

    def pose_arm_for_drawing(self, T_base_cam: np.ndarray) -> None:
        """Put the arm where IK (from its current configuration) puts the camera at ``T_base_cam``.

        No planning and no collision checks: for re-drawing a recorded path (episode videos), so
        the arm's own parts show where they were; never a way to execute a motion.
        """
        ik = self.planner.solve(np.asarray(T_base_cam, dtype=float), q_start=self.q)
        self._set_q(ik.q)

    @property
    def table(self) -> TableTop:
        """The table's box (base frame), for records that draw the scene."""
        return TABLE

    def visible_pixels(self, T_base_cam: np.ndarray | None = None) -> dict[str, int]:
        """Pixels showing each object, from the wrist camera or from ``T_base_cam``."""
        bodies = self.renderer.body_ids(self.data, T_base_cam)
        counts = np.bincount(bodies[bodies >= 0].ravel(), minlength=self.model.nbody)
        return {name: int(counts[body]) for name, body in self.built.object_bodies.items()}

    @property
    def answerable_pixels(self) -> int:
        """Pixels the target (group, :meth:`target_pixels`) must cover to count as identifiable."""
        return int(np.ceil(self.answerable_fraction * self.intrinsics.width * self.intrinsics.height))

    def target_pixels(self, T_base_cam: np.ndarray | None = None, *, downscale: int = 1) -> int:
        """Pixels showing the scene's target group, from the wrist camera or from ``T_base_cam``.

        The group (:attr:`~apvlm.core.scene.Scene.target_group`: the target, or for a count query
        the n objects counted) shows over n times the pixels of its least visible member: the
        group is identifiable when each member covers at least 1 / n of the threshold. For the
        target alone, its own pixels.

        With ``downscale`` k > 1: counted in a render of (W // k) x (H // k) px (at least 16 x 16)
        from ``T_base_cam`` and scaled back to the full resolution, rounded.
        """
        if downscale < 1:
            raise ConfigError(f"downscale must be at least 1, got {downscale}")
        group = self.scene.target_group
        if downscale == 1:
            visible = self.visible_pixels(T_base_cam)
            return len(group) * min(visible[name] for name in group)
        renderer = self._lookahead.get(downscale)
        if renderer is None:
            width = max(16, self.intrinsics.width // downscale)
            height = max(16, self.intrinsics.height // downscale)
            renderer = SceneRenderer(self.model, width=width, height=height, share=self.renderer)
            self._lookahead[downscale] = renderer
        scale = (self.intrinsics.width * self.intrinsics.height) / (renderer.width * renderer.height)
        bodies = renderer.body_ids(self.data, T_base_cam)
        least = min(np.count_nonzero(bodies == self.built.object_bodies[name]) for name in group)
        return int(round(len(group) * least * scale))

    @contextmanager
    def _arm_at_home(self) -> Iterator[None]:
        """The arm at its home configuration for the block, then back where it was."""
        q = self.data.qpos.copy()
        self._set_q(self.planner.home_q)
        try:
            yield
        finally:
            self._set_q(q)

    def target_pixels_arm_at_home(self, T_base_cam: np.ndarray, *, downscale: int = 1) -> int:
        """:meth:`target_pixels` from ``T_base_cam`` with the arm at its home configuration.

        The same count whatever the episode did before: for a reference view that every method
        of a trial shares.
        """
        with self._arm_at_home():
            return self.target_pixels(T_base_cam, downscale=downscale)

    def check_camera_from_home(self, T_base_cam: np.ndarray) -> PlanCheck:
        """Whether the camera could move from the home view to ``T_base_cam``: bounds, IK, collisions.

        Planned from the home configuration, so the answer is the same wherever the arm is now;
        the arm does not move.
        """
        T_base_cam = np.asarray(T_base_cam, dtype=float)
        outside = self.outside(T_base_cam)
        if outside is not None:
            return PlanCheck(False, outside)
        plan = self.planner.plan(T_base_cam, q_start=self.planner.home_q, shortest=False)
        return PlanCheck(plan.ok, plan.reason)

    def target_identifiable(self, T_base_cam: np.ndarray | None = None) -> bool:
        """Ground truth: the target (group) covers at least :attr:`answerable_pixels` from this view."""
        return self.target_pixels(T_base_cam) >= self.answerable_pixels

    def objects(self) -> tuple[ObjectPose, ...]:
        """Every object as placed for this trial, in the scene file's order."""
        return tuple(self.object_pose(o.spec.name) for o in self.placement.objects)

    def object_pose(self, name: str) -> ObjectPose:
        """The object called ``name`` as placed for this trial."""
        placed = self.placement.by_name(name)
        return ObjectPose(
            name=name,
            inside=placed.spec.inside,
            T_base_obj=placed.T_base_obj,
            footprint_radius=placed.shape.footprint_radius,
            half_height=placed.shape.half_height,
        )

    # -- motion ---------------------------------------------------------------------------------

    def plan_camera(self, T_base_cam: np.ndarray, *, shortest: bool = True) -> Plan:
        """Plan without moving: IK, limits and collisions along the path (not the bounds).

        ``shortest=False`` settles for any collision-free path (see :meth:`MotionPlanner.plan`).
        """
        return self.planner.plan(np.asarray(T_base_cam, dtype=float), q_start=self.q, shortest=shortest)

    def outside(self, T_base_cam: np.ndarray) -> str | None:
        """Why ``T_base_cam`` is outside :attr:`bounds` (``outside workspace: ...``), or None when inside."""
        position = T_base_cam[:3, 3]
        if self.bounds.contains(position):
            return None
        return f"outside workspace: camera position {np.round(position, 3).tolist()} m"

    def check_camera(self, T_base_cam: np.ndarray) -> PlanCheck:
        """Whether :meth:`move_camera` to ``T_base_cam`` would succeed: bounds, IK, collisions; no motion."""
        T_base_cam = np.asarray(T_base_cam, dtype=float)
        outside = self.outside(T_base_cam)
        if outside is not None:
            return PlanCheck(False, outside)
        plan = self.plan_camera(T_base_cam, shortest=False)  # whether a path exists, not which
        return PlanCheck(plan.ok, plan.reason)

    def move_camera(self, T_base_cam: np.ndarray) -> Motion:
        """Move the camera to ``T_base_cam`` when it is inside the bounds, reachable and collision-free."""
        T_base_cam = np.asarray(T_base_cam, dtype=float)
        outside = self.outside(T_base_cam)
        if outside is not None:
            return self._refused(outside)
        plan = self.plan_camera(T_base_cam)
        if not plan.ok:
            return self._refused(plan.reason)
        return self._execute(plan.q_path)

    def go_home(self) -> Motion:
        """Move the camera back to the home view."""
        return self.move_camera(self.T_base_home)

    def approach_path(self) -> np.ndarray:
        """The camera's path (N, 3) [m] from the ready configuration :attr:`q_ready` to the home
        view, planned (on first call, then kept) by the world's planner; empty when the planner
        finds none. Nothing moves.

        The process keeps the last few by trial and arm configurations (the methods of a trial
        that run in one sweep worker plan it once).
        """
        if self._approach is None:
            key = f"{self.trial_key}|{self.q_ready.tobytes().hex()}|{self.planner.home_q.tobytes().hex()}"
            known = _APPROACHES.get(key)
            if known is None:
                plan = self.planner.plan(self.T_base_home, q_start=self.q_ready)
                known = (
                    np.array([self.planner.camera_pose(q)[:3, 3] for q in plan.q_path]) if plan.ok else np.empty((0, 3))
                )
                _APPROACHES[key] = known
                while len(_APPROACHES) > _APPROACHES_SIZE:
                    _APPROACHES.popitem(last=False)
            self._approach = known
        return self._approach.copy()

    def _refused(self, reason: str | None) -> Motion:
        return Motion(False, reason, np.empty((0, 3)), 0.0, 0.0)

    def _execute(self, q_path: np.ndarray) -> Motion:
        cam = np.array([self.planner.camera_pose(q)[:3, 3] for q in q_path])
        arm = q_path[:, self.built.qpos_ids]
        duration = float(np.abs(np.diff(arm, axis=0)).max(axis=1).sum() / self.robot.max_joint_speed)
        self._set_q(q_path[-1])
        return Motion(True, None, cam, path_length(cam), duration)
