"""A voxel occupancy map of the workspace, fused from depth images, and ray casting through it.

The map behind the information-gain next-best-view baseline (:mod:`apvlm.methods.nbv`): a
regular grid of cubic cells over a box of the base frame, each *unknown* (never observed),
*free* or *occupied*. Depth images are fused with clamped log-odds (as OctoMap does): the cell a
ray ends in gains ``log_odds_hit``, the cells it crossed gain ``log_odds_miss``; a cell with
positive log-odds is occupied. Rays that end on the table (z within half a cell of
``table_height``) mark their crossed cells free and nothing occupied, since the table top is
the map's floor and known.

Ray casting (:meth:`VoxelMap.count_revealed`) samples rays at fixed steps of at most
``step_fraction`` of a cell, all rays and all candidate views at once in numpy: a ray passes
through free and unknown cells and stops at the first occupied one (the optimistic convention of
Breyer et al. 2022, active_grasp); the gain of a view is the number of distinct unknown cells of
a region of interest its rays reach.

Everything is in the base frame, metres; camera frames are OpenCV's (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apvlm.core.errors import ApvlmError
from apvlm.perception.camera import Intrinsics

__all__ = ["UNKNOWN", "FREE", "OCCUPIED", "VoxelMapError", "Box", "VoxelMap", "ray_box_interval"]

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
"""Cell states returned by :meth:`VoxelMap.states`."""


class VoxelMapError(ApvlmError):
    """A voxel map was set up or used with inconsistent arguments."""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the base frame.

    Attributes:
        lo: (3,) lower corner [m].
        hi: (3,) upper corner [m].
    """

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not all(h > lo for lo, h in zip(self.lo, self.hi, strict=True)):
            raise VoxelMapError(f"a box needs lo < hi on every axis, got lo={self.lo}, hi={self.hi}")

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre [m]."""
        return (np.asarray(self.lo) + np.asarray(self.hi)) / 2.0

    def corners(self) -> np.ndarray:
        """(8, 3) corners [m]."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        return np.array(
            [[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
        )

    @classmethod
    def around(cls, points: np.ndarray, *, margin: float = 0.0) -> Box:
        """The smallest box holding ``points`` (N, 3) [m], grown by ``margin`` [m] on every side."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return cls(tuple(points.min(0) - margin), tuple(points.max(0) + margin))


def ray_box_interval(origins: np.ndarray, directions: np.ndarray, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """Where rays cross a box (slab method).

    Args:
        origins: (..., 3) ray origins [m].
        directions: (..., 3) ray directions (unit or not; ``t`` is in their units).
        box: The box.

    Returns:
        ``(t_in, t_out)``, each (...,): the ray parameters of entry (clipped at 0) and exit; a ray
        that misses the box (or whose box lies behind it) has ``t_out <= t_in``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / directions
        t0 = (np.asarray(box.lo) - origins) * inv
        t1 = (np.asarray(box.hi) - origins) * inv
    lo, hi = np.fmin(t0, t1), np.fmax(t0, t1)  # fmin/fmax skip the NaNs of axis-parallel rays
    t_in = np.maximum(np.nanmax(lo, axis=-1), 0.0)
    t_out = np.nanmin(hi, axis=-1)
    return t_in, t_out


class VoxelMap:
    """Unknown / free / occupied cells over a box of the base frame.

    Args:
        bounds: The mapped box [m]; its floor should be the table top.
        voxel_size: Edge of a cell [m].
        table_height: Height of the table top [m]; depth points within half a cell of it are
            table, not obstacles.
        max_range: Depth beyond this [m] counts as no return (free space up to the range).
        log_odds_hit, log_odds_miss: Log-odds added for a ray's end cell and its crossed cells.
        log_odds_clamp: (low, high) bounds of the log-odds, so a cell can change its mind.
        step_fraction: Ray sampling step as a fraction of ``voxel_size`` (<= 1; smaller is more
            exact and slower).
    """

    def __init__(
        self,
        bounds: Box,
        *,
        voxel_size: float = 0.01,
        table_height: float = 0.0,
        max_range: float = 1.5,
        log_odds_hit: float = 0.85,
        log_odds_miss: float = -0.4,
        log_odds_clamp: tuple[float, float] = (-2.0, 3.5),
        step_fraction: float = 0.5,
    ) -> None:
        if not voxel_size > 0.0:
            raise VoxelMapError(f"voxel_size must be positive [m], got {voxel_size}")
        if not 0.0 < step_fraction <= 1.0:
            raise VoxelMapError(f"step_fraction must lie in (0, 1], got {step_fraction}")
        if not (log_odds_hit > 0.0 > log_odds_miss):
            raise VoxelMapError("log_odds_hit must be positive and log_odds_miss negative")
        self.bounds = bounds
        self.voxel_size = float(voxel_size)
        self.origin = np.asarray(bounds.lo, dtype=float)
        extent = np.asarray(bounds.hi) - self.origin
        nx, ny, nz = (int(n) for n in np.ceil(extent / voxel_size - 1e-9))
        self.shape: tuple[int, int, int] = (nx, ny, nz)
        self.table_height = float(table_height)
        self.max_range = float(max_range)
        self.log_odds_hit = float(log_odds_hit)
        self.log_odds_miss = float(log_odds_miss)
        self.log_odds_clamp = (float(log_odds_clamp[0]), float(log_odds_clamp[1]))
        self.step_fraction = float(step_fraction)
        self.log_odds = np.zeros(self.shape, dtype=np.float32)
        self.observed = np.zeros(self.shape, dtype=bool)
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)

    # -- cells ----------------------------------------------------------------------------------

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(np.prod(self.shape))

    def states(self) -> np.ndarray:
        """(nx, ny, nz) uint8 state of every cell: :data:`UNKNOWN`, :data:`FREE` or :data:`OCCUPIED`."""
        out = np.where(self.log_odds > 0.0, OCCUPIED, FREE).astype(np.uint8)
        out[~self.observed] = UNKNOWN
        return out

    def cell_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cells holding ``points`` (N, 3) [m, base frame]: ((N, 3) int index, (N,) bool inside)."""
        ijk = np.floor((np.asarray(points, dtype=float) - self.origin) / self.voxel_size).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=-1)
        return ijk, inside

    def state_at(self, points: np.ndarray) -> np.ndarray:
        """(N,) state of the cells holding ``points`` (N, 3) [m]; :data:`UNKNOWN` outside the map."""
        ijk, inside = self.cell_index(np.asarray(points, dtype=float).reshape(-1, 3))
        out = np.full(len(ijk), UNKNOWN, dtype=np.uint8)
        states = self.states()
        out[inside] = states[tuple(ijk[inside].T)]
        return out

    def centres(self) -> np.ndarray:
        """(nx, ny, nz, 3) cell centres [m]."""
        axes = [self.origin[a] + (np.arange(n) + 0.5) * self.voxel_size for a, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def cells_in(self, box: Box) -> np.ndarray:
        """(M,) flat indices of the cells whose centres lie in ``box``, in C order."""
        # Cell k has its centre at origin + (k + 0.5) * voxel_size: invert per axis.
        lo = np.ceil((np.asarray(box.lo) - self.origin) / self.voxel_size - 0.5 - 1e-9).astype(int)
        hi = np.floor((np.asarray(box.hi) - self.origin) / self.voxel_size - 0.5 + 1e-9).astype(int)
        lo, hi = np.maximum(lo, 0), np.minimum(hi, np.asarray(self.shape) - 1)
        if np.any(hi < lo):
            return np.empty(0, dtype=np.int64)
        i, j, k = np.meshgrid(*(np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)), indexing="ij")
        return (np.stack([i, j, k], axis=-1).reshape(-1, 3) @ self._strides).astype(np.int64)

    # -- fusion ---------------------------------------------------------------------------------

    def integrate(
        self, depth: np.ndarray | None, T_base_cam: np.ndarray, intrinsics: Intrinsics, *, stride: int = 4
    ) -> int:
        """Fuse one depth image.

        Args:
            depth: (H, W) depth along the optical axis [m]; 0, NaN or beyond ``max_range`` is no return.
            T_base_cam: (4, 4) camera pose, OpenCV axes, base frame.
            intrinsics: The camera's intrinsics (of the depth image).
            stride: Use every ``stride``-th pixel in both directions.

        Returns:
            The number of rays fused.
        """
        if depth is None:
            raise VoxelMapError("no depth image to fuse: the observation was made without one (observe(depth=True))")
        depth = np.asarray(depth, dtype=np.float64)
        if depth.shape != (intrinsics.height, intrinsics.width):
            raise VoxelMapError(f"depth is {depth.shape}, the intrinsics say {(intrinsics.height, intrinsics.width)}")
        v, u = np.mgrid[stride // 2 : intrinsics.height : stride, stride // 2 : intrinsics.width : stride]
        d = depth[v, u].ravel()
        rays_cam = np.stack(
            [(u.ravel() - intrinsics.cx) / intrinsics.fx, (v.ravel() - intrinsics.cy) / intrinsics.fy, np.ones(d.size)],
            axis=1,
        )
        norms = np.linalg.norm(rays_cam, axis=1)
        t_hit = d * norms  # depth is along the optical axis; t is along the ray
        returned = np.isfinite(t_hit) & (d > 0.0) & (t_hit <= self.max_range)
        t_hit = np.where(returned, t_hit, self.max_range)
        R, origin = np.asarray(T_base_cam)[:3, :3], np.asarray(T_base_cam)[:3, 3]
        dirs = (rays_cam / norms[:, None]) @ R.T
        ends = origin + dirs * t_hit[:, None]

        hit = returned & (ends[:, 2] > self.table_height + 0.5 * self.voxel_size)
        hit_ijk, hit_in = self.cell_index(ends)
        hit_cells = hit_ijk[hit & hit_in] @ self._strides
        # Free cells: samples before the end cell, clipped to the map.
        t_in, t_out = ray_box_interval(origin[None], dirs, self.bounds)
        t_stop = np.minimum(t_out, t_hit - 0.5 * self.voxel_size)
        missed = np.zeros(self.size, dtype=bool)
        step = self.step_fraction * self.voxel_size
        for chunk in np.array_split(np.arange(len(dirs)), max(1, len(dirs) // 4096)):
            start, stop = t_in[chunk], t_stop[chunk]
            if not np.any(stop > start):
                continue
            n = int(np.ceil(np.max(stop - start) / step)) + 1
            t = start[:, None] + step * np.arange(n)[None, :]
            valid = t < stop[:, None]
            points = origin + dirs[chunk][:, None, :] * t[..., None]
            ijk, inside = self.cell_index(points[valid])
            missed[ijk[inside] @ self._strides] = True
        missed[hit_cells] = False  # a cell seen as a surface in this image is not also free
        flat = self.log_odds.reshape(-1)
        lo, hi = self.log_odds_clamp
        flat[missed] = np.clip(flat[missed] + self.log_odds_miss, lo, hi)
        hit_unique = np.unique(hit_cells)
        flat[hit_unique] = np.clip(flat[hit_unique] + self.log_odds_hit, lo, hi)
        observed = self.observed.reshape(-1)
        observed[missed] = True
        observed[hit_unique] = True
        return int(len(dirs))

    # -- ray casting ----------------------------------------------------------------------------

    def count_revealed(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        t_far: np.ndarray,
        *,
        roi: Box,
        states: np.ndarray | None = None,
        unknown_blocks: bool = False,
        max_samples: int = 4_000_000,
    ) -> np.ndarray:
        """How many distinct unknown cells of ``roi`` each view's rays reach.

        Each ray runs from its view's origin to ``t_far``, through free and unknown cells, and
        stops at the first occupied cell. Cells outside the map count as free. With
        ``unknown_blocks``, unknown cells outside ``roi`` stop a ray too: only space known to be
        free is trusted on the way to the region (inside it, unknown cells are what is counted).

        Args:
            origins: (C, 3) camera centres of C views [m].
            directions: (C, R, 3) unit ray directions of each view, base frame.
            t_far: (C, R) where each ray stops [m] (e.g. its exit from ``roi``); <= 0 for unused rays.
            roi: The region whose unknown cells count.
            states: The map's :meth:`states` when the caller already has them.
            unknown_blocks: Whether unknown cells outside ``roi`` stop rays.
            max_samples: Bound on the samples held in memory at once (rays are processed in chunks).

        Returns:
            (C,) int gains.
        """
        origins = np.asarray(origins, dtype=np.float32)
        directions = np.asarray(directions, dtype=np.float32)
        t_far = np.asarray(t_far, dtype=np.float32)
        n_views, n_rays = t_far.shape
        if directions.shape != (n_views, n_rays, 3) or origins.shape != (n_views, 3):
            raise VoxelMapError(
                f"origins {origins.shape}, directions {directions.shape} and t_far {t_far.shape} "
                "must be (C, 3), (C, R, 3) and (C, R)"
            )
        gains = np.zeros(n_views, dtype=np.int64)
        if n_views == 0 or not np.any(t_far > 0):
            return gains
        states = self.states() if states is None else states
        roi_cells = self.cells_in(roi)
        if roi_cells.size == 0:
            return gains
        # Look-up tables over the flat map plus one slot for "outside": state and ROI-local index.
        flat_state = np.append(states.reshape(-1), np.uint8(FREE))
        roi_local = np.full(self.size + 1, -1, dtype=np.int32)
        roi_local[roi_cells] = np.arange(roi_cells.size, dtype=np.int32)
        counted_unknown = (flat_state == UNKNOWN) & (roi_local >= 0)
        blocks = flat_state == OCCUPIED
        if unknown_blocks:
            blocks |= (flat_state == UNKNOWN) & (roi_local < 0)
        # Ragged sampling: each used ray gets as many samples as its own length needs, so short
        # rays (low views) cost less than long ones; rays are flattened one after another.
        step = np.float32(self.step_fraction * self.voxel_size)
        view_of = np.broadcast_to(np.arange(n_views)[:, None], t_far.shape)
        used = t_far > 0
        far = t_far[used]
        ray_view = view_of[used]
        # Rays in cell units: the cell of a sample is floor(start + direction * t) per axis.
        inv_voxel = np.float32(1.0 / self.voxel_size)
        ray_start = ((origins - self.origin.astype(np.float32)) * inv_voxel)[ray_view]  # (n, 3)
        ray_step = directions[used] * (inv_voxel * step)  # cell units per sample
        n_samples = np.ceil(far / step).astype(np.int64)
        nx, ny, nz = self.shape
        seen = np.zeros(n_views * roi_cells.size, dtype=bool)
        bounds = np.cumsum(n_samples)
        first = 0
        while first < len(far):
            # Rays [first, last) hold at most max_samples samples (at least one ray).
            base = bounds[first - 1] if first else 0
            last = max(first + 1, int(np.searchsorted(bounds, base + max_samples, side="right")))
            counts = n_samples[first:last]
            ray = np.repeat(np.arange(first, last), counts)
            start = np.cumsum(counts) - counts
            # sample index within its ray (exact in int32), then the sample's midpoint in steps
            index = np.arange(int(counts.sum()), dtype=np.int32) - np.repeat(start, counts).astype(np.int32)
            k = index.astype(np.float32) + np.float32(0.5)
            flat = np.zeros(len(ray), dtype=np.int32)
            inside = np.ones(len(ray), dtype=bool)
            for axis, (n, stride) in enumerate(zip((nx, ny, nz), (ny * nz, nz, 1), strict=True)):
                c = np.floor(ray_start[ray, axis] + ray_step[ray, axis] * k).astype(np.int32)
                inside &= (c >= 0) & (c < n)
                flat += c * stride
            flat[~inside] = self.size
            occupied = blocks[flat].astype(np.int32)
            # A sample counts when no sample of its ray up to it was occupied.
            hits = np.cumsum(occupied, dtype=np.int32)
            before = np.repeat(hits[start] - occupied[start], counts)
            take = (hits == before) & counted_unknown[flat]
            keys = ray_view[ray[take]].astype(np.int64) * roi_cells.size + roi_local[flat[take]]
            seen[keys] = True
            first = last
        return seen.reshape(n_views, roi_cells.size).sum(1).astype(np.int64)
