"""The reference view PE, OE and OSR are measured against: the best view of the target, per trial.

The paper scores the final pose against a "target position" and "target orientation" it never
defines. apvlm derives its reference (``best-view``, the default) from the trial's ground truth
by the oracle's own visibility measure, over poses the action spaces can take:

- **Candidates**: the ``3Dx`` candidate lattice (:func:`~apvlm.episode.actions.candidate_actions`):
  every point of the 3D cube 0.1 m apart in x and y at the levels 0.1, 0.2 and 0.3 m (the cube's
  floor lies on the table), each looking straight down or rotated by -35 or +35 degrees about
  base x: 441 poses with the default grid. Every space that rotates (3Dx, 3DxN, 3Dxy: the
  spaces the paper reports an OE for) can take each of them exactly, so their OE carries no
  error their actions cannot remove; the spaces that only look straight down cannot match a
  tilted reference's orientation (the report prints no OE for them, as the paper), and a 2D
  space's camera is always 0.3 m up. One reference serves every method of a trial.
- **Measure**: the target's pixels in a segmentation render from the pose
  (:meth:`~apvlm.world.ground_truth.GroundTruth.target_pixels`, what the oracle analyzer and
  policy count; for a count query's group, n times its least visible member's), with the arm
  at its home configuration so that the count does not depend on where an episode left the
  arm. Unlike the oracle policy, the count is not saturated at the identifiability threshold:
  the reference is the view that shows the target best, not the first one that suffices.
- **Order**: most target pixels at full resolution first; equal counts go to the pose nearest
  the home view, then to fewer rotations, then to the lattice's order.
- **Reachable**: the first pose in that order the arm can move to from the home view
  (:meth:`~apvlm.world.ground_truth.GroundTruth.check_camera_from_home`: bounds, IK, collisions).
- **Cost, bounded**: poses whose view does not contain the target's centre (each group
  member's) are skipped without a render. The rest are taken in the order of an upper bound on
  their count (the target's bounding sphere projected into the image; for a group, n times the
  least of its members') and rendered at 1/8 resolution only while the bound can still beat the
  best coarse counts found; the top few (:data:`REFINE`) by coarse count are
  rendered again at full resolution, and reachability is checked only until one passes (at most
  :data:`MAX_CHECKS` checks). The result depends on the trial only, so a process keeps the last
  few (:data:`CACHE_SIZE`) by trial (:attr:`~apvlm.world.ground_truth.GroundTruth.trial_key`):
  the other methods of a trial that run in the same worker find it there.

When no candidate shows the target or none is reachable, there is no derived reference and the
metrics fall back to the scene's goal view (the record says so). The scene file's hand-picked
``[goal]`` stays available beside it: when a scene has one, the errors against it are recorded
too (``pe_goal``, ``oe_deg_goal``, ``oracle_hit_goal``), and a report chooses which it shows.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import heapq
import json
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from apvlm.core.errors import ConfigError
from apvlm.core.files import write_atomic
from apvlm.episode.actions import Action, action_space, candidate_actions, make_grid
from apvlm.world.ground_truth import GroundTruth
from apvlm.world.protocol import World

__all__ = [
    "CANDIDATE_SPACE",
    "Reference",
    "REFERENCES",
    "reference_kind",
    "ReferenceView",
    "best_view",
    "shared_references",
]

Reference = Literal["best-view", "goal"]
"""What PE, OE and OSR are measured against: the derived best view, or the scene file's ``[goal]``."""

REFERENCES: tuple[Reference, ...] = get_args(Reference)

CANDIDATE_SPACE = "3Dx"
COARSE_DOWNSCALE = 8  # coarse renders at 1/8 of the camera's width and height
REFINE = 3  # coarse-best candidates rendered again at full resolution, per round
MAX_CHECKS = 25  # reachability checks before giving up
CACHE_SIZE = 32  # trials whose reference a process keeps
_BOUND_FACTOR = 1.5  # slack of the projected-sphere bound over a (quantised) coarse count


def reference_kind(name: str) -> Reference:
    """``name`` as a :data:`Reference`; :class:`ConfigError` naming the choices otherwise."""
    for kind in REFERENCES:
        if kind == name:
            return kind
    raise ConfigError(f"reference must be one of {', '.join(REFERENCES)}, not {name!r}")


@dataclass(frozen=True)
class ReferenceView:
    """The derived reference view of a trial, and what finding it cost.

    Attributes:
        T_base_cam: (4, 4) the reference camera pose (OpenCV axes, base frame).
        action: The candidate it is, as the ``3Dx`` space names it (e.g. ``(1; 2; 1) rot x +35``).
        target_pixels: The target's pixels from it at full resolution (arm at home).
        identifiable: Whether those reach the identifiability threshold.
        candidates: Poses in the candidate set.
        coarse_renders, full_renders, checks: Renders at 1/8 and at full resolution, and
            reachability checks, spent finding it.
        seconds: Wall time this episode spent on it [s]: finding it, or looking it up in the
            process's cache of recent trials or in the folder a sweep shares them through.
    """

    T_base_cam: np.ndarray = field(repr=False)
    action: str
    target_pixels: int
    identifiable: bool
    candidates: int
    coarse_renders: int
    full_renders: int
    checks: int
    seconds: float


def _in_view_and_bound(
    poses: np.ndarray, centre: np.ndarray, radius: float, world: World
) -> tuple[np.ndarray, np.ndarray]:
    """(N,) whether each pose's image contains the target's centre, and an upper bound on its pixels.

    The bound is the area of the target's bounding sphere projected into the image (an ellipse
    of about pi f^2 tan^2(a) / cos^3(t), a the sphere's half-angle, t its angle off the optical
    axis), with slack, capped at the image's area.
    """
    k = world.intrinsics
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    p = np.einsum("nji,nj->ni", R, centre[None] - t)  # the centre in each camera frame
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k.fx * p[:, 0] / z + k.cx
        v = k.fy * p[:, 1] / z + k.cy
    in_view = (z > 0) & (u >= -0.5) & (u < k.width - 0.5) & (v >= -0.5) & (v < k.height - 0.5)
    area = float(k.width * k.height)
    distance = np.linalg.norm(p, axis=1)
    inside = distance <= radius * 1.05
    with np.errstate(divide="ignore", invalid="ignore"):
        tan2 = radius**2 / np.maximum(distance**2 - radius**2, 1e-12)
        cos_off = np.clip(z / np.maximum(distance, 1e-12), 1e-3, 1.0)
        bound = _BOUND_FACTOR * np.pi * k.fx * k.fy * tan2 / cos_off**3
    bound = np.where(inside, area, np.minimum(bound, area))
    return in_view, bound


def _coarse_stream(
    truth: GroundTruth, poses: np.ndarray, order: np.ndarray, bound: np.ndarray, ties: np.ndarray, counter: list[int]
) -> Iterator[int]:
    """Candidate indices by most coarse pixels (then ``ties``), rendering only as far as needed.

    ``order`` lists the indices by decreasing ``bound``; a render is made only while the next
    bound could still reach the best count rendered so far (branch and bound). ``ties`` (N,)
    ranks equal counts (lower first). ``counter[0]`` counts the renders.
    """
    heap: list[tuple[int, float, int]] = []
    i = 0
    while True:
        while i < len(order) and (not heap or -heap[0][0] <= bound[order[i]]):
            j = int(order[i])
            pixels = truth.target_pixels_arm_at_home(poses[j], downscale=COARSE_DOWNSCALE)
            counter[0] += 1
            i += 1
            if pixels > 0:
                heapq.heappush(heap, (-pixels, float(ties[j]), j))
        if not heap:
            return
        yield heapq.heappop(heap)[2]


_CACHE: OrderedDict[str, ReferenceView | None] = OrderedDict()
_SHARED: list[Path] = []  # the folder references are shared through, while shared_references holds


@contextlib.contextmanager
def shared_references(folder: str | Path) -> Iterator[None]:
    """Within the block, :func:`best_view` shares the references it caches through ``folder``
    with every process that does the same: one JSON file per trial, derived by the first process
    that needs it while the others wait for it (a lock file each). A sweep's workers run their
    episodes in it, on a folder of the sweep's own that no other code writes. A folder that cannot
    be used only stops the sharing: each process then derives what it needs.
    """
    _SHARED.append(Path(folder))
    try:
        yield
    finally:
        _SHARED.pop()


@functools.lru_cache(maxsize=4)
def _candidates(anchor: bytes) -> tuple[list[Action], np.ndarray]:
    """The candidate actions and their camera poses (N, 4, 4) on the grid anchored at ``anchor``
    (the bytes of a (4, 4) float array)."""
    space = action_space(CANDIDATE_SPACE)
    grid = make_grid(space, np.frombuffer(anchor, dtype=float).reshape(4, 4))
    assert grid is not None  # 3Dx has the 3D grid
    actions = candidate_actions(space, grid)
    poses = np.stack([a.camera_pose() for a in actions])
    poses.setflags(write=False)
    return actions, poses


def _cache_key(world: World, truth: GroundTruth) -> str:
    k = world.intrinsics
    anchor = np.round(np.asarray(world.markers.reference.T_base_marker, dtype=float), 9)
    home = np.round(np.asarray(world.T_base_home, dtype=float), 9)
    return "|".join(
        [
            truth.trial_key,
            anchor.tobytes().hex(),
            home.tobytes().hex(),
            repr((k.width, k.height, k.fx, k.fy, k.cx, k.cy)),
        ]
    )


def best_view(world: World, truth: GroundTruth, *, cache: bool = True) -> ReferenceView | None:
    """The trial's reference view (see the module docs); ``None`` when no candidate shows the
    target or none is reachable from the home view.

    The same for every method of a trial: it reads only the trial's ground truth, the marker
    layout the grid is anchored on and the home view, never where the arm is now.

    Args:
        world: The world the episode ran in (its markers, intrinsics and home view).
        truth: Its ground truth (target pixels and reachability, both from the arm's home).
        cache: Look the trial up in (and add it to) the process's cache of recent trials.
    """
    if not cache:
        return _derive(world, truth)
    start = time.perf_counter()
    key = _cache_key(world, truth)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        found = _CACHE[key]
    else:
        found = _CACHE[key] = _shared(key, world, truth) if _SHARED else _derive(world, truth)
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    if found is None:
        return None
    return dataclasses.replace(found, T_base_cam=found.T_base_cam.copy(), seconds=time.perf_counter() - start)


def _shared(key: str, world: World, truth: GroundTruth) -> ReferenceView | None:
    """The reference of ``key`` from the shared folder, derived and stored there by the first
    process to need it."""
    path = _SHARED[-1] / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 - held while deriving
    except OSError:
        return _derive(world, truth)
    with lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, or its process dies
        except OSError:
            return _derive(world, truth)
        with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
            stored = json.loads(path.read_text())
            if stored["key"] == key:
                return None if stored["reference"] is None else _from_dict(stored["reference"])
        derived = _derive(world, truth)
        with contextlib.suppress(OSError):
            reference = None if derived is None else {**vars(derived), "T_base_cam": derived.T_base_cam.tolist()}
            write_atomic(path, json.dumps({"key": key, "reference": reference}))
        return derived


def _from_dict(stored: dict[str, Any]) -> ReferenceView:
    return ReferenceView(**{**stored, "T_base_cam": np.array(stored["T_base_cam"], dtype=float)})


def _derive(world: World, truth: GroundTruth) -> ReferenceView | None:
    start = time.perf_counter()
    anchor = np.asarray(world.markers.reference.T_base_marker, dtype=float)
    actions, poses = _candidates(anchor.tobytes())
    group = [truth.object_pose(name) for name in truth.scene.target_group]
    views = [
        _in_view_and_bound(poses, m.centre_base, float(np.hypot(m.footprint_radius, m.half_height)), world)
        for m in group
    ]
    in_view = np.logical_and.reduce([v for v, _ in views])
    bound = len(group) * np.minimum.reduce([b for _, b in views])  # a group's count: n times its least member's
    seen = np.flatnonzero(in_view)
    order = seen[np.argsort(-bound[seen], kind="stable")]
    home = np.asarray(world.T_base_home)[:3, 3]
    turns = np.array([(a.rot_x_deg != 0) + (a.rot_y_deg != 0) for a in actions])
    # equal counts: nearest home (to the micrometre), then fewer rotations, then the lattice's order
    distance = np.round(np.linalg.norm(poses[:, :3, 3] - home, axis=1), 6)
    ties = np.empty(len(actions), dtype=int)
    ties[np.lexsort((np.arange(len(actions)), turns, distance))] = np.arange(len(actions))
    counter = [0]
    full = checks = 0
    stream = _coarse_stream(truth, poses, order, bound, ties, counter)
    found: tuple[int, int] | None = None  # (full pixels, index)
    while found is None and checks < MAX_CHECKS:
        batch = [j for j in (next(stream, -1) for _ in range(REFINE)) if j >= 0]
        if not batch:
            break
        refined = []
        for j in batch:
            pixels = truth.target_pixels_arm_at_home(poses[j])
            full += 1
            refined.append((-pixels, float(ties[j]), j))
        refined.sort()
        for negative, _, j in refined:
            if checks >= MAX_CHECKS:
                break
            checks += 1
            if truth.check_camera_from_home(poses[j]).ok:
                found = (-negative, j)
                break
    if found is None:
        return None
    pixels, j = found
    return ReferenceView(
        T_base_cam=np.array(poses[j]),
        action=actions[j].describe(),
        target_pixels=int(pixels),
        identifiable=pixels >= truth.answerable_pixels,
        candidates=len(actions),
        coarse_renders=counter[0],
        full_renders=full,
        checks=checks,
        seconds=time.perf_counter() - start,
    )
