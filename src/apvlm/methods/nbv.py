"""Information-gain next-best-view: a classical active-perception baseline (Breyer et al. 2022).

After active_grasp's planner, in AP-VLM's set-up so that only the choice of views differs:

1. Each wrist-camera depth image is fused into a voxel map of the workspace
   (:class:`~apvlm.methods.voxels.VoxelMap`: unknown, free, occupied).
2. The chosen VLM's Perception Analyzer (the same ``analyzer`` prompt and reply as AP-VLM; with
   the ``oracle`` spec, the ground-truth analyzer) judges the view; an answer with enough
   confidence ends the episode.
3. Otherwise every candidate of the configured action space (default 3Dx:
   :func:`~apvlm.episode.actions.candidate_actions`, grid points and allowed rotations) is scored by ray
   casting: its information gain is the number of distinct unknown cells of the region of
   interest (the bounding box of the queried object's host container, or of the target itself
   when it has none) that its rays reach before an occupied cell. Rays are aimed at the region
   only (a ``rays_per_axis`` x ``rays_per_axis`` lattice over its image in the candidate's view),
   so all candidates are scored in one vectorised pass.
4. Utility = gain / (cells of the region) - ``cost_per_m`` x straight distance from the
   camera [m]. The best candidates are tried in utility order (the motion planner refuses the
   unreachable ones without moving, at most ``max_move_attempts``); the episode ends when no
   candidate reveals at least ``min_gain_fraction`` of the region, or after ``max_iterations``
   analyzer verdicts.

Choices where active_grasp differs: it scores a TSDF with a grasp-oriented region and rays of a
full low-resolution image; here the region is the container (the query is about its contents)
and rays go where the region is, which keeps one scoring of the 441 candidates of 3Dx well under
200 ms on two cores (``benchmarks/nbv_scoring.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.episode.actions import Action, action_space, candidate_actions, make_grid
from apvlm.episode.limits import EpisodeLimits, LimitReached, LimitWatch
from apvlm.episode.loop import AgentConfig, Budget, Episode, Step, conclude, verdict_limit
from apvlm.methods.voxels import Box, VoxelMap, ray_box_interval
from apvlm.perception.camera import Intrinsics
from apvlm.vlm import Request, VLMClient
from apvlm.vlm.replies import AnalyzerReply
from apvlm.world.ground_truth import GroundTruth
from apvlm.world.protocol import World

__all__ = ["NBVConfig", "ScoredView", "NextBestView", "region_of_interest", "run_nbv"]


@dataclass(frozen=True)
class NBVConfig:
    """How the next-best-view baseline runs.

    Attributes:
        action_space: The AP-VLM action space whose candidates are scored.
        max_iterations: The iteration budget (as AP-VLM: 10); ``budget`` says what it counts.
        budget: ``moves`` or ``verdicts``, as :attr:`apvlm.episode.loop.AgentConfig.budget`.
        confidence_threshold: Confidence at which an answer ends the episode.
        voxel_size: Edge of a map cell [m].
        map_lo, map_hi: Corners of the mapped box [m, base frame]; the floor is the table top.
        roi_margin: Margin around the region of interest's bounding box [m].
        rays_per_axis: Rays per candidate along each image axis of the region.
        min_gain_fraction: Smallest gain, as a fraction of the region's cells, worth a move.
        cost_per_m: Utility lost per metre of camera travel (gain fraction per metre).
        max_move_attempts: Candidates tried (in utility order) before giving up on an iteration.
        depth_stride: Fuse every ``depth_stride``-th depth pixel in both directions.
        point_step: Lattice of point action spaces, in grid units (as the oracle's).
        unknown_blocks: Whether unknown cells outside the region stop rays (only known free
            space is trusted on the way); False is active_grasp's optimistic ray casting.
    """

    action_space: str = "3Dx"
    max_iterations: int = 10
    budget: Budget = "moves"
    confidence_threshold: float = 0.7
    voxel_size: float = 0.01
    map_lo: tuple[float, float, float] = (-0.4, 0.0, 0.0)
    map_hi: tuple[float, float, float] = (0.4, 0.8, 0.4)
    roi_margin: float = 0.02
    rays_per_axis: int = 12
    min_gain_fraction: float = 0.01
    cost_per_m: float = 0.1
    max_move_attempts: int = 25
    depth_stride: int = 4
    point_step: float = 0.5
    unknown_blocks: bool = False


@dataclass(frozen=True)
class ScoredView:
    """One candidate with its score.

    Attributes:
        action: The candidate action.
        gain: Unknown cells of the region its rays reach.
        gain_fraction: ``gain`` over the region's cells.
        distance: Straight distance from the current camera position [m].
        utility: ``gain_fraction - cost_per_m * distance``.
    """

    action: Action
    gain: int
    gain_fraction: float
    distance: float
    utility: float

    def describe(self) -> str:
        """One line for the step's attempts, e.g. ``(1; 2; 3) rot x +35: gain 120 cells (4.2 %), 0.31 m away``."""
        return (
            f"{self.action.describe()}: gain {self.gain} cells ({100 * self.gain_fraction:.1f} %), "
            f"{self.distance:.2f} m away"
        )


def region_of_interest(truth: GroundTruth, *, margin: float = 0.02) -> Box:
    """The box whose unknown cells count: the target's host container, or the target itself.

    The object's own bounding cylinder (footprint radius, resting height) is posed by its
    placement and boxed in the base frame, so a tilted container gets a box that holds it.

    Args:
        truth: The ground truth (the scene's target and the objects' true poses).
        margin: Grown on every side [m]; the box never goes below the table.
    """
    target = truth.scene.target
    placed = truth.object_pose(target.inside or target.name)
    r, h = placed.footprint_radius, 2.0 * placed.half_height
    local = np.array([[x, y, z, 1.0] for x in (-r, r) for y in (-r, r) for z in (0.0, h)])
    corners = (placed.T_base_obj @ local.T).T[:, :3]
    box = Box.around(corners, margin=margin)
    return Box(box.lo[:2] + (max(box.lo[2], 0.0),), box.hi)


def _camera_rays(poses: np.ndarray, roi: Box, intrinsics: Intrinsics, *, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rays of each candidate through an ``n`` x ``n`` lattice over the region's image.

    Args:
        poses: (C, 4, 4) candidate T_base_cam, OpenCV axes.
        roi: The region of interest.
        intrinsics: The camera's intrinsics.
        n: Rays per image axis.

    Returns:
        ``(directions, t_far)``: (C, n*n, 3) unit directions in the base frame and (C, n*n) the
        ray parameter [m] of each ray's exit from the region (0 when it misses it, or when the
        region is not in view).
    """
    R = poses[:, :3, :3]
    t = poses[:, :3, 3]
    corners = roi.corners()  # (8, 3)
    p_cam = np.einsum("cji,ckj->cki", R, corners[None] - t[:, None, :])  # R^T (p - t)
    z = p_cam[..., 2]
    in_front = z > 1e-3
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * p_cam[..., 0] / z + intrinsics.cx
        v = intrinsics.fy * p_cam[..., 1] / z + intrinsics.cy
    all_front = in_front.all(axis=1)
    w, h = intrinsics.width - 1.0, intrinsics.height - 1.0
    # A region partly behind the camera: aim over the whole image.
    u0 = np.where(all_front, np.clip(np.where(in_front, u, np.inf).min(axis=1), 0, w), 0.0)
    u1 = np.where(all_front, np.clip(np.where(in_front, u, -np.inf).max(axis=1), 0, w), w)
    v0 = np.where(all_front, np.clip(np.where(in_front, v, np.inf).min(axis=1), 0, h), 0.0)
    v1 = np.where(all_front, np.clip(np.where(in_front, v, -np.inf).max(axis=1), 0, h), h)
    visible = in_front.any(axis=1) & (u1 > u0) & (v1 > v0)
    frac = (np.arange(n) + 0.5) / n
    uu = u0[:, None] + (u1 - u0)[:, None] * frac[None, :]  # (C, n)
    vv = v0[:, None] + (v1 - v0)[:, None] * frac[None, :]
    U = np.repeat(uu[:, :, None], n, axis=2).reshape(len(poses), -1)
    V = np.repeat(vv[:, None, :], n, axis=1).reshape(len(poses), -1)
    d_cam = np.stack(
        [(U - intrinsics.cx) / intrinsics.fx, (V - intrinsics.cy) / intrinsics.fy, np.ones_like(U)], axis=-1
    )
    d_cam /= np.linalg.norm(d_cam, axis=-1, keepdims=True)
    directions = np.einsum("cij,crj->cri", R, d_cam)
    t_in, t_out = ray_box_interval(t[:, None, :], directions, roi)
    t_far = np.where((t_out > t_in) & visible[:, None], t_out, 0.0)
    return directions, t_far


class NextBestView:
    """The planner's state over one episode: the map, the region, the candidates.

    Args:
        world: The world (its intrinsics, markers and bounds).
        truth: The ground truth the region of interest comes from (where the queried object is).
        config: The baseline's configuration.
    """

    def __init__(self, world: World, truth: GroundTruth, config: NBVConfig = NBVConfig()) -> None:
        self.world = world
        self.config = config
        self.map = VoxelMap(Box(config.map_lo, config.map_hi), voxel_size=config.voxel_size)
        self.roi = region_of_interest(truth, margin=config.roi_margin)
        self.roi_cells = int(self.map.cells_in(self.roi).size)
        space = action_space(config.action_space)
        grid = make_grid(space, world.markers.reference.T_base_marker)
        if grid is None:
            raise ConfigError(
                f"NBV scores the candidate views of an action space, and {space.name} has none; "
                "choose one that moves the camera (e.g. 3Dx)"
            )
        inside = [
            a
            for a in candidate_actions(space, grid, point_step=config.point_step)
            if world.bounds.contains(np.asarray(a.position_base))
        ]
        self.candidates = inside
        self.poses = np.array([a.camera_pose() for a in inside]).reshape(-1, 4, 4)
        self._rays = _camera_rays(self.poses, self.roi, world.intrinsics, n=config.rays_per_axis)
        self.visited: list[np.ndarray] = []

    def integrate(self, depth: np.ndarray | None, T_base_cam: np.ndarray) -> None:
        """Fuse a wrist-camera depth image (H, W) [m] taken from ``T_base_cam`` (4, 4)."""
        self.map.integrate(depth, T_base_cam, self.world.intrinsics, stride=self.config.depth_stride)
        self.visited.append(np.asarray(T_base_cam, dtype=float))

    def gains(self) -> np.ndarray:
        """(C,) information gain [cells] of every candidate in the current map."""
        directions, t_far = self._rays
        return self.map.count_revealed(
            self.poses[:, :3, 3], directions, t_far, roi=self.roi, unknown_blocks=self.config.unknown_blocks
        )

    def score(self, T_base_cam: np.ndarray) -> list[ScoredView]:
        """All candidates not yet visited, best first, scored from the camera at ``T_base_cam``."""
        gains = self.gains()
        here = np.asarray(T_base_cam)[:3, 3]
        distance = np.linalg.norm(self.poses[:, :3, 3] - here, axis=1)
        fraction = gains / max(1, self.roi_cells)
        utility = fraction - self.config.cost_per_m * distance
        out = []
        for k in np.argsort(-utility, kind="stable"):
            if self._visited(self.poses[k]):
                continue
            out.append(
                ScoredView(self.candidates[k], int(gains[k]), float(fraction[k]), float(distance[k]), float(utility[k]))
            )
        return out

    def _visited(self, T: np.ndarray) -> bool:
        return any(
            np.linalg.norm(V[:3, 3] - T[:3, 3]) < 0.02 and np.trace(V[:3, :3].T @ T[:3, :3]) > 3.0 - 0.001
            for V in self.visited
        )


def run_nbv(
    world: World,
    analyzer_client: VLMClient,
    config: NBVConfig = NBVConfig(),
    *,
    query: str,
    truth: GroundTruth,
    on_step: Callable[[Step], None] | None = None,
    limits: EpisodeLimits = EpisodeLimits(),
) -> Episode:
    """Run one information-gain next-best-view episode; the world starts at home.

    Args:
        world: The world, camera at home.
        analyzer_client: The VLM whose Perception Analyzer judges each view (``oracle`` for
            ground truth).
        config: The baseline's configuration.
        query: The question to answer.
        truth: The ground truth: the region of interest (where the queried object is) and the
            episode's scoring.
        on_step: Called with each step as it finishes.
        limits: The episode's deadline and the VLM transport failures in a row that end it.

    Returns:
        The episode, recorded like AP-VLM's (its ``method`` is ``NBV``); termination
        ``answered``, ``max_iterations``, ``no_gain`` (no candidate reveals enough),
        ``no_reachable_view``, ``deadline`` or ``vlm_unavailable``.

    Raises:
        ConfigError: The action space has no candidate views (NAP), or the world's camera gives
            no depth.
    """
    planner = NextBestView(world, truth, config)
    watch = LimitWatch(limits)
    steps: list[Step] = []
    trajectory = [world.T_base_cam[:3, 3]]
    best_answer, best_confidence = "", 0.0
    final_answer, final_confidence = "", 0.0
    termination = "max_iterations"
    obs = world.observe(depth=True)
    verdicts = verdict_limit(config.max_iterations, config.budget)
    for t in range(verdicts):
        step = Step(index=t, T_base_cam=obs.T_base_cam, observation=obs)
        steps.append(step)
        if obs.depth is None:
            raise ConfigError(
                "NBV fuses depth images, and the world's camera gives none (its observations "
                "have depth None); use a world with a depth camera"
            )
        planner.integrate(obs.depth, obs.T_base_cam)
        try:
            record = analyzer_client.complete(
                Request("analyzer", {"query": query}, [(obs.rgb, "Current camera view")], reply_model=AnalyzerReply),
                deadline_s=watch.time_left(),
            )
            step.calls.append(record)
            watch.note(record)
        except LimitReached as limit:  # the episode's deadline, or the VLM is unavailable
            step.outcome = termination = limit.termination
            step.attempts.append(str(limit))
            break
        verdict = record.reply_as(AnalyzerReply)
        step.analysis = verdict
        if verdict is not None and verdict.answerable and verdict.answer and verdict.confidence >= best_confidence:
            best_answer, best_confidence = verdict.answer, verdict.confidence
        if verdict is not None and verdict.answerable and verdict.confidence >= config.confidence_threshold:
            step.outcome = termination = "answered"
            final_answer, final_confidence = verdict.answer, verdict.confidence
            break
        if t == verdicts - 1:
            step.outcome = "max_iterations"
            break
        ranked = [s for s in planner.score(obs.T_base_cam) if s.gain_fraction >= config.min_gain_fraction]
        if not ranked:
            step.outcome = termination = "no_gain"
            step.attempts.append(f"no candidate reveals {100 * config.min_gain_fraction:.1f} % of the region")
            break
        moved = False
        for scored in ranked[: config.max_move_attempts]:
            motion = world.move_camera(scored.action.camera_pose())
            if step.try_motion(scored.action, motion, description=scored.describe()):
                trajectory.extend(motion.camera_path[1:])
                moved = True
                break
        if not moved:
            step.outcome = termination = "no_reachable_view"
            break
        if on_step is not None:
            on_step(step)
        obs = world.observe(depth=True)
    if on_step is not None:
        on_step(steps[-1])
    return conclude(
        world,
        truth,
        query=query,
        method="NBV",
        config=AgentConfig(
            max_iterations=config.max_iterations,
            budget=config.budget,
            confidence_threshold=config.confidence_threshold,
        ),
        steps=steps,
        trajectory=np.asarray(trajectory),
        termination=termination,
        answer=final_answer,
        confidence=final_confidence,
        best_guess=best_answer,
    )
