"""What a scene must be to be the table top it says: each kind's envelope, the table, the bounds.

A scene file is checked against these rules when it is loaded (:mod:`apvlm.core.scene`), so a
scene that cannot be built as written (objects cutting into each other, off the table or out of
the arms' reach, a ball larger than its mug, an object below the table or floating above it) fails
with one line naming the field, instead of failing later in the simulator with a misleading
message, or running with an impossible layout. ``docs/scene-format.md`` states the rules.

Envelope: every kind's shape (the simulator builds it, world/sim/objects.py, from these numbers) fits in
a vertical prism in the object's frame: a convex :attr:`Envelope.outline` in the xy plane, from
z = 0 to :attr:`Envelope.top` (a container's slanted wall segments reach a little beyond its
nominal radius and height, by less than the wall's thickness). Placement takes :attr:`Envelope.radius` (the footprint about the
object's axis) and a container's cavity from here.

Layout: a top-level object is turned by ``euler_deg`` and rests on the table with its axis at
``pos[0:2]`` (world/sim/placement.py); its *footprint* is the outline of its turned
envelope projected on the table, widened by the scene's jitter (every shift of at most ``pos_m``
and turn of at most ``yaw_deg`` about its axis). Footprints of two top-level objects must not
meet, and each must lie on :data:`TABLE_X` x :data:`TABLE_Y`.

Contents: a container holds at most :data:`MAX_CONTENTS` objects, which placement stands side by
side on its floor as :func:`packing` arranges them (round a ring, or in a row); the pack's reach
about its centre must leave :data:`CLEARANCE_M` inside the cavity's radius at the floor, and no
content may be taller than the cavity is deep.

Goal: the ``[goal]`` view's camera position lies over the table top, at most
``REACH_M[1]`` from the robot's base in the table plane (jitter included: it moves with the
target's group) and :data:`GOAL_HEIGHT_M` above the table, where the arms reach it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.geometry import euler_xyz_to_matrix

__all__ = [
    "CLEARANCE_M",
    "CRATE_LID_DEG",
    "Envelope",
    "GOAL_HEIGHT_M",
    "LIFT_M",
    "MAX_CONTENTS",
    "MAX_OBJECTS",
    "REACH_M",
    "SIZE_RANGE_M",
    "TABLE_X",
    "TABLE_Y",
    "envelope",
    "layout_problem",
    "packing",
]

TABLE_X = (-0.75, 0.75)
"""The table top's extent along base x [m] (its top face is z = 0)."""
TABLE_Y = (-0.3, 0.9)
"""The table top's extent along base y [m]; the robot's base stands at (0, 0)."""
REACH_M = (0.2, 0.7)
"""Horizontal distance [m] from the robot's base at which a top-level object's axis may stand,
jitter included: nearer, it stands under the arm; further, the arms cannot look down on it."""
GOAL_HEIGHT_M = (0.03, 0.4)
"""The goal view's camera height above the table [m]: from the camera workspace's floor
(:class:`apvlm.world.WorkspaceBounds`) to the highest straight-down view the objects' reach
(:data:`REACH_M`) was checked at, 0.7 m from the base. A bound of sanity as that one is: a goal
outside it is out of reach, one inside may still be unreachable at the edge (the packaged
scenes' tests check their goals)."""
SIZE_RANGE_M = (0.001, 0.3)
"""Every ``size`` value [m] lies in this range."""
LIFT_M = 0.005
"""The largest ``pos[2]`` [m], a top-level object's lift above resting on the table; more floats."""
MAX_OBJECTS = 32
"""The most objects a scene holds (MuJoCo renders at most 1000 materials; a table top holds far fewer)."""
MAX_CONTENTS = 4
"""The most objects one container holds (placement packs them side by side on its floor, :func:`packing`)."""
CLEARANCE_M = 0.0015
"""The gap [m] placement leaves between a content object and its container's floor and wall, and
at least between two contents of one container."""

CRATE_LID_DEG = 35.0
"""How far a ``crate``'s lid stands open [deg], turned up about its hinge on the box's -y top edge."""

_SIDES = 16  # round outlines are circumscribed regular polygons of this many sides
_YAW_STEP = math.radians(5.0)  # the jitter's turns are sampled at most this far apart


@dataclass(frozen=True)
class Envelope:
    """Where an object of a kind and size lies, in its own frame (z up, base on z = 0).

    Attributes:
        radius: The radius of the smallest vertical cylinder about the axis holding it [m].
        height: Its height [m].
        outline: (n, 2) convex polygon [m], counter-clockwise, holding its footprint in the xy plane.
        top: The top of the prism over :attr:`outline` that holds every part [m] (at least ``height``).
        cavity_floor: For containers, the height of the inside floor [m]; else None.
        cavity_radius: For containers, the radius of the cavity at its floor [m]; else None.
    """

    radius: float
    height: float
    outline: np.ndarray
    top: float
    cavity_floor: float | None = None
    cavity_radius: float | None = None


class _Object(Protocol):
    """What the checks read of an object (:class:`apvlm.core.scene.SceneObject`)."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def pos(self) -> tuple[float, float, float]: ...
    @property
    def euler_deg(self) -> tuple[float, float, float]: ...
    @property
    def inside(self) -> str | None: ...
    def dims(self) -> dict[str, float]: ...


class _Jitter(Protocol):
    """What the checks read of the jitter (:class:`apvlm.core.scene.Jitter`)."""

    @property
    def pos_m(self) -> float: ...
    @property
    def yaw_deg(self) -> float: ...


class _Goal(Protocol):
    """What the checks read of the goal view (:class:`apvlm.core.scene.Goal`)."""

    @property
    def pos(self) -> tuple[float, float, float]: ...


class _Scene(Protocol):
    """What the checks read of a scene (:class:`apvlm.core.scene.Scene`, which calls them while it is validated)."""

    @property
    def objects(self) -> Sequence[_Object]: ...

    @property
    def goal(self) -> _Goal | None: ...

    @property
    def jitter(self) -> _Jitter: ...


def _circle(radius: float) -> np.ndarray:
    angles = 2.0 * np.pi * (np.arange(_SIDES) + 0.5) / _SIDES
    r = radius / math.cos(math.pi / _SIDES)
    return np.column_stack([r * np.cos(angles), r * np.sin(angles)])


def _rect(hx: float, hy: float) -> np.ndarray:
    return np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])


def envelope(kind: str, d: dict[str, float]) -> Envelope:
    """The envelope of an object ``kind`` with sizes ``d`` [m] (the kind's defaults filled in).

    A catalogue kind (:mod:`apvlm.core.catalogue`) has the envelope of its form.
    """
    if kind in CATALOGUE:
        kind = CATALOGUE[kind].form
    if kind == "crate":  # a box of outer x, y, z with a lid hinged on its -y top edge, open CRATE_LID_DEG
        x, y, z, t = d["x"], d["y"], d["z"], d["wall"]
        rise = y * math.sin(math.radians(CRATE_LID_DEG)) + t
        return Envelope(0.5 * math.hypot(x, y), z, _rect(x / 2, y / 2), z + rise, 1.5 * t, 0.5 * min(x, y) - t)
    if kind in ("mug", "cup", "tin", "bowl"):
        r, h, t = d["radius"], d["height"], d["wall"]
        if kind == "mug":
            reach = 0.35 * h  # the handle: an arc of capsules on the -x side
            handle = np.array([[-(r + reach + 0.006), 0.006], [-(r + reach + 0.006), -0.006]])
            outline = _hull(np.vstack([_circle(r + t), handle]))
            return Envelope(r + reach + 0.006, h, outline, h + t, 1.5 * t, r - t)
        if kind == "tin":  # the rolled rim stands 1 mm out
            return Envelope(r + 0.001, h, _circle(r + 0.001 + t), h + t, 2.0 * t, r - t)
        floor_radius = (0.78 if kind == "cup" else 0.45) * r
        return Envelope(r, h, _circle(r + t), h + t, 1.5 * t, floor_radius - t)
    if kind == "ball":
        r = d["radius"]
        return Envelope(r, 2.0 * r, _circle(r), 2.0 * r)
    if kind == "strawberry":
        r = d["radius"]  # the body's radius; the leaves reach a little further
        return Envelope(r, 3.0 * r, _circle(1.05 * r), 3.0 * r)
    if kind == "cylinder":
        return Envelope(d["radius"], d["height"], _circle(d["radius"]), d["height"])
    if kind == "cube":
        e = d["edge"]
        return Envelope(e / math.sqrt(2.0), e, _rect(e / 2, e / 2), e)
    x, y, z = d["x"], d["y"], d["z"]
    if kind == "lego":  # studs 0.18 z high
        return Envelope(0.5 * math.hypot(x, y), 1.18 * z, _rect(x / 2, y / 2), 1.18 * z)
    if kind == "box":
        return Envelope(0.5 * math.hypot(x, y), z, _rect(x / 2, y / 2), z)
    raise ValueError(f"unknown kind {kind!r}")


def _hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of (n, 2) points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def half(seq: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _footprint(obj: _Object, yaw_deg: float) -> tuple[np.ndarray, float]:
    """A top-level object's footprint on the table: a convex polygon (base frame) and the extra
    margin [m] its sampled jitter turns leave out (the shift is added by the caller)."""
    env = envelope(obj.kind, obj.dims())
    prism = np.vstack([np.column_stack([env.outline, np.full(len(env.outline), z)]) for z in (0.0, env.top)])
    R = euler_xyz_to_matrix(np.deg2rad(obj.euler_deg))
    flat = (prism @ R.T)[:, :2]
    yaw = math.radians(yaw_deg)
    steps = max(1, math.ceil(2.0 * yaw / _YAW_STEP)) if yaw > 0 else 0
    turns = np.linspace(-yaw, yaw, steps + 1) if steps else np.zeros(1)
    turned = [flat @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]) for a in turns]
    reach = float(np.max(np.linalg.norm(flat, axis=1)))
    margin = reach * (1.0 - math.cos(yaw / steps)) if steps else 0.0  # an arc's furthest from its chord
    return _hull(np.vstack(turned)) + np.asarray(obj.pos[:2]), margin


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """The distance [m] between two convex polygons; 0 when they meet."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.min(axis=0) > pb.max(axis=0)) | (pb.min(axis=0) > pa.max(axis=0))):
            break  # a separating axis: they do not meet
    else:
        return 0.0
    return min(_points_to_edges(a, b), _points_to_edges(b, a))


def _points_to_edges(points: np.ndarray, poly: np.ndarray) -> float:
    """The least distance [m] from any of ``points`` (n, 2) to any edge of the polygon ``poly`` (m, 2)."""
    q = poly[None]
    d = np.roll(poly, -1, axis=0)[None] - q  # (1, m, 2) each edge's direction
    rel = points[:, None] - q  # (n, m, 2)
    t = np.clip((rel * d).sum(axis=-1) / np.maximum((d * d).sum(axis=-1), 1e-18), 0.0, 1.0)
    return float(np.sqrt(((rel - t[..., None] * d) ** 2).sum(axis=-1)).min())


def packing(contents: Sequence[Envelope]) -> tuple[np.ndarray, float]:
    """How contents of these envelopes stand together on a cavity's floor, each two at least
    :data:`CLEARANCE_M` apart.

    One content stands on the pack's centre. Two or more stand either evenly round a *ring*
    about it, the first on its +x side (the ring's radius is set by the largest footprint
    radius, so they never meet whatever their turn), or side by side in a *row* along y, their
    outlines' bounding boxes (in the container's frame, whose orientation they take) that far
    apart: whichever reaches less far from the centre (the ring on a tie). Round things pack
    best in a ring; things that lie, a brick, a battery, a screw, best in a row.

    Returns:
        (n, 2) the contents' axes relative to the pack's centre, in the container's xy plane [m],
        and the pack's reach: the radius about its centre that holds every footprint [m].
    """
    n = len(contents)
    if n == 1:
        return np.zeros((1, 2)), contents[0].radius
    largest = max(env.radius for env in contents)
    ring = (largest + 0.5 * CLEARANCE_M) / math.sin(math.pi / n)
    angles = 2.0 * np.pi * np.arange(n) / n
    best = ring * np.column_stack([np.cos(angles), np.sin(angles)]), ring + largest
    lo = np.array([env.outline.min(axis=0) for env in contents])  # (n, 2) each outline's bounding box
    hi = np.array([env.outline.max(axis=0) for env in contents])
    widths = hi[:, 1] - lo[:, 1]
    low_edges = np.concatenate([[0.0], np.cumsum(widths + CLEARANCE_M)[:-1]]) - 0.5 * (
        widths.sum() + (n - 1) * CLEARANCE_M
    )
    row = np.column_stack([np.zeros(n), low_edges - lo[:, 1]])
    far = np.maximum(np.abs(row + lo), np.abs(row + hi))  # (n, 2) each box's furthest x and y from the centre
    reach = float(np.hypot(far[:, 0], far[:, 1]).max())
    return (row, reach) if reach < best[1] else best


def layout_problem(scene: _Scene) -> str | None:
    """The first way ``scene`` breaks the rules (the module docs), naming the field; None when it keeps them."""
    if len(scene.objects) > MAX_OBJECTS:
        return f"objects: a scene holds at most {MAX_OBJECTS} objects (found {len(scene.objects)})"
    envs = [envelope(o.kind, o.dims()) for o in scene.objects]
    index = {o.name: i for i, o in enumerate(scene.objects)}
    shift, yaw = scene.jitter.pos_m, scene.jitter.yaw_deg
    footprints: list[tuple[int, np.ndarray, float]] = []
    for i, (obj, env) in enumerate(zip(scene.objects, envs, strict=True)):
        floor, room = env.cavity_floor, env.cavity_radius
        if floor is not None and room is not None and (room <= 0.0 or floor >= env.height):
            return f"objects[{i}].size: a wall of {obj.dims()['wall']:g} m leaves the {obj.kind} no cavity"
        if obj.inside is not None:
            continue
        lift = obj.pos[2]
        if lift < 0.0:
            return f"objects[{i}].pos[2]: {lift:g} m puts the {obj.kind} below the table (0 rests it on the table)"
        if lift > LIFT_M:
            return (
                f"objects[{i}].pos[2]: {lift:g} m leaves the {obj.kind} floating (at most {LIFT_M:g} m above resting)"
            )
        distance = math.hypot(obj.pos[0], obj.pos[1])
        lo, hi = REACH_M
        if distance - shift < lo or distance + shift > hi:
            return (
                f"objects[{i}].pos: {distance:.3g} m from the robot's base"
                + (f" (jitter {shift:g} m)" if shift else "")
                + f"; an object stands {lo:g} to {hi:g} m from it, within the arms' reach"
            )
        polygon, margin = _footprint(obj, yaw)
        pad = shift + margin
        (x0, y0), (x1, y1) = polygon.min(axis=0) - pad, polygon.max(axis=0) + pad
        if x0 < TABLE_X[0] or x1 > TABLE_X[1] or y0 < TABLE_Y[0] or y1 > TABLE_Y[1]:
            return (
                f"objects[{i}].pos: the {obj.kind} reaches off the table top "
                f"(x {TABLE_X[0]:g} to {TABLE_X[1]:g} m, y {TABLE_Y[0]:g} to {TABLE_Y[1]:g} m)"
            )
        for j, other, other_pad in footprints:
            gap = _distance(polygon, other)
            if gap <= pad + other_pad:
                return (
                    f"objects[{i}].pos: the {obj.kind} {obj.name!r} overlaps objects[{j}] {scene.objects[j].name!r}"
                    + (" when jittered" if gap > 0.0 else "")
                    + " (their footprints on the table meet)"
                )
        footprints.append((i, polygon, pad))
    held: dict[str, list[Envelope]] = {}  # container name -> its contents' envelopes so far
    for i, (obj, env) in enumerate(zip(scene.objects, envs, strict=True)):
        if obj.inside is None:
            continue
        host = envs[index[obj.inside]]
        if host.cavity_radius is None or host.cavity_floor is None:
            continue  # not a container: the reference check names it
        packed = held.setdefault(obj.inside, [])
        packed.append(env)
        if len(packed) > MAX_CONTENTS:
            return (
                f"objects[{i}].inside: {obj.inside!r} already holds {MAX_CONTENTS} objects, the most a container holds"
            )
        room = host.cavity_radius - CLEARANCE_M
        _, reach = packing(packed)
        if reach > room:
            if len(packed) == 1:
                return (
                    f"objects[{i}].size: the {obj.kind} ({env.radius:.3g} m from its axis) does not fit in "
                    f"{obj.inside!r} (room for {room:.3g} m at its floor)"
                )
            return (
                f"objects[{i}].inside: the {len(packed)} objects inside {obj.inside!r}, packed on its floor, "
                f"reach {reach:.3g} m from its axis (room for {room:.3g} m at its floor)"
            )
        depth = host.height - host.cavity_floor
        if env.height > depth:
            return f"objects[{i}].size: the {obj.kind} ({env.height:.3g} m high) is taller than {obj.inside!r} is deep ({depth:.3g} m)"
    return None if scene.goal is None else _goal_problem(scene.goal, shift)


def _goal_problem(goal: _Goal, shift: float) -> str | None:
    """How the goal view's position, moved by up to ``shift`` [m], is out of the arms' reach; None when it is not."""
    x, y, z = goal.pos
    if x - shift < TABLE_X[0] or x + shift > TABLE_X[1] or y - shift < TABLE_Y[0] or y + shift > TABLE_Y[1]:
        return (
            f"goal.pos: ({x:g}, {y:g}) m is not over the table top "
            f"(x {TABLE_X[0]:g} to {TABLE_X[1]:g} m, y {TABLE_Y[0]:g} to {TABLE_Y[1]:g} m)"
            + (f" when jittered by {shift:g} m" if shift else "")
        )
    distance = math.hypot(x, y)
    if distance + shift > REACH_M[1]:
        return (
            f"goal.pos: {distance:.3g} m from the robot's base"
            + (f" (jitter {shift:g} m)" if shift else "")
            + f"; the goal view stands at most {REACH_M[1]:g} m from it, within the arms' reach"
        )
    lo, hi = GOAL_HEIGHT_M
    if not lo <= z <= hi:
        return f"goal.pos[2]: {z:g} m above the table; the goal view is {lo:g} to {hi:g} m above it, within the arms' reach"
    return None
