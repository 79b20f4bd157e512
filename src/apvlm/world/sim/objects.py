"""Procedural objects of real geometry, built from MuJoCo primitives: the geometric kinds, and
the types every kind's shape is made of (parts that collide, details that are only drawn, their
meshes and looks; :mod:`apvlm.world.sim.shapes` makes any kind's shape).

Containers (mug, cup, tin, bowl) are hollow: a floor and a wall of thin segments, so a camera
sees into them only from where a real one would, and their contents are occluded by real walls
in the renders. Everything is expressed in the object's own frame: z up, the base resting on
z = 0, the opening (for containers) at the top. What placement needs (the footprint, the height,
a container's cavity) is the kind's envelope (:func:`apvlm.core.scene_rules.envelope`), which
the scene checks use too; the parts lie inside it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from apvlm.core.geometry import rot_y, rot_z

__all__ = [
    "Built",
    "Detail",
    "Look",
    "Mesh",
    "Part",
    "ObjectShape",
    "align_z",
    "geometric_built",
    "support_min_z",
]


@dataclass(frozen=True)
class Part:
    """One primitive geom in the object frame.

    Attributes:
        type: MuJoCo geom type name: ``box``, ``cylinder``, ``sphere``, ``capsule``, ``ellipsoid``.
        size: MuJoCo size semantics (half sizes; cylinder/capsule: radius, half length) in [m].
        pos: (3,) centre in [m].
        R: (3, 3) orientation.
        rgba: Colour; ``None`` takes the object's colour.
        visible: Whether it is drawn; a catalogue kind's collision primitives are not (its
            :class:`Detail` geoms show what it looks like), so the planner checks a few
            primitives while the renders show the detail.
    """

    type: str
    size: tuple[float, ...]
    pos: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    rgba: tuple[float, float, float, float] | None = None
    visible: bool = True


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the object frame, made from arrays.

    Attributes:
        vertices: (n, 3) positions [m].
        faces: (m, 3) vertex indices, counter-clockwise seen from outside.
        texcoords: (n, 2) texture coordinates in [0, 1], or None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    texcoords: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Look:
    """A material of an object's details: a colour, a finish and, maybe, a texture.

    Attributes:
        name: Unique within the object.
        rgba: Colour (multiplies the texture).
        texture: (H, W, 3) uint8 image, or None for a plain colour.
        specular, shininess, reflectance: MuJoCo material finish, each in [0, 1].
    """

    name: str
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texture: np.ndarray | None = None
    specular: float = 0.3
    shininess: float = 0.5
    reflectance: float = 0.0


@dataclass(frozen=True, eq=False)
class Detail:
    """A drawn geom that nothing collides with: a mesh, or a primitive, in a :class:`Look`.

    Attributes:
        look: The name of the object's look it wears.
        mesh: The mesh, for a mesh geom; else None.
        type: The primitive's MuJoCo type name when ``mesh`` is None.
        size: The primitive's MuJoCo size [m].
        pos: (3,) centre [m] of a primitive (a mesh's vertices are in the object frame).
        R: (3, 3) orientation of a primitive.
    """

    look: str
    mesh: Mesh | None = None
    type: str = "mesh"
    size: tuple[float, ...] = ()
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))


@dataclass(frozen=True)
class ObjectShape:
    """The parts of an object and what placement needs to know about it.

    Attributes:
        parts: The geoms.
        rgba: Default colour.
        cavity_floor: For containers, height of the inside floor [m]; else None.
        inner_radius: For containers, radius of the cavity at its floor [m]; else None.
        opening_height: For containers, height of the rim [m]; else None.
        half_height: Half of the object's height when resting [m].
        footprint_radius: Radius of the smallest vertical cylinder holding the object [m].
        specular: Material specularity (high for the metal tin).
        details: Drawn geoms that do not collide (a catalogue kind's look).
        looks: The materials of the details.
    """

    parts: tuple[Part, ...]
    rgba: tuple[float, float, float, float]
    cavity_floor: float | None = None
    inner_radius: float | None = None
    opening_height: float | None = None
    half_height: float = 0.0
    footprint_radius: float = 0.0
    specular: float = 0.3
    details: tuple[Detail, ...] = ()
    looks: tuple[Look, ...] = ()


@dataclass(frozen=True)
class Built:
    """What a kind's builder makes: the parts, the default colour, the specularity and the look."""

    parts: tuple[Part, ...]
    rgba: tuple[float, float, float, float]
    specular: float = 0.3
    details: tuple[Detail, ...] = ()
    looks: tuple[Look, ...] = ()


_SEGMENTS = 32


def _frustum_wall(r_bottom: float, r_top: float, z0: float, z1: float, thickness: float) -> list[Part]:
    """A ring of thin boxes from radius ``r_bottom`` at ``z0`` to ``r_top`` at ``z1`` (outer radii)."""
    slant = np.hypot(r_top - r_bottom, z1 - z0)
    tilt = np.arctan2(r_top - r_bottom, z1 - z0)
    r_mid = 0.5 * (r_bottom + r_top) - 0.5 * thickness * np.cos(tilt)
    half_tangent = (0.5 * (r_bottom + r_top)) * np.tan(np.pi / _SEGMENTS) * 1.05
    parts = []
    for k in range(_SEGMENTS):
        angle = 2.0 * np.pi * k / _SEGMENTS
        R = rot_z(angle) @ rot_y(tilt)
        pos = np.array([r_mid * np.cos(angle), r_mid * np.sin(angle), 0.5 * (z0 + z1)])
        parts.append(Part("box", (0.5 * thickness, half_tangent, 0.5 * slant), pos, R))
    return parts


def _disc(radius: float, thickness: float, z: float = 0.0) -> Part:
    return Part("cylinder", (radius, 0.5 * thickness), np.array([0.0, 0.0, z + 0.5 * thickness]))


def _mug(d: dict[str, float]) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    floor = 1.5 * t
    parts = [_disc(r, floor), *_frustum_wall(r, r, floor, h, t)]
    # Handle on the object's -x side: an arc of capsules from below the rim to above the floor.
    arc = np.linspace(-0.45 * np.pi, 0.45 * np.pi, 6)
    reach, centre = 0.35 * h, 0.5 * h
    points = [np.array([-r - reach * np.cos(a) + 0.004, 0.0, centre + reach * np.sin(a) * 1.1]) for a in arc]
    for p, q in itertools.pairwise(points):
        axis = q - p
        length = float(np.linalg.norm(axis))
        R = align_z(axis / length)
        parts.append(Part("capsule", (0.006, 0.5 * length), 0.5 * (p + q), R))
    return Built(tuple(parts), (0.75, 0.12, 0.10, 1.0))


def _cup(d: dict[str, float]) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    rb = 0.78 * r
    floor = 1.5 * t
    parts = [_disc(rb, floor), *_frustum_wall(rb, r, floor, h, t)]
    return Built(tuple(parts), (0.20, 0.45, 0.80, 1.0))


def _tin(d: dict[str, float]) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    floor = 2 * t
    parts = [_disc(r, floor), *_frustum_wall(r, r, floor, h, t)]
    # A rolled rim, as on a real tin can.
    parts.append(Part("cylinder", (r + 0.001, 0.002), np.array([0.0, 0.0, floor + 0.002])))
    return Built(tuple(parts), (0.72, 0.74, 0.78, 1.0), specular=0.9)


def _bowl(d: dict[str, float]) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    rb = 0.45 * r
    floor = 1.5 * t
    z_mid = 0.45 * h
    r_mid = 0.85 * r
    parts = [_disc(rb, floor), *_frustum_wall(rb, r_mid, floor, z_mid, t), *_frustum_wall(r_mid, r, z_mid, h, t)]
    return Built(tuple(parts), (0.92, 0.90, 0.85, 1.0))


def _ball(d: dict[str, float]) -> Built:
    r = d["radius"]
    return Built((Part("sphere", (r,), np.array([0.0, 0.0, r])),), (0.96, 0.96, 0.94, 1.0))


def _strawberry(d: dict[str, float]) -> Built:
    r = d["radius"]
    body_h = 1.25 * r
    parts = [
        Part("ellipsoid", (r, r, body_h), np.array([0.0, 0.0, body_h])),
        Part("ellipsoid", (0.7 * r, 0.7 * r, 0.6 * body_h), np.array([0.0, 0.0, 0.55 * body_h])),
    ]
    green = (0.15, 0.55, 0.12, 1.0)
    for k in range(5):
        a = 2 * np.pi * k / 5
        R = rot_z(a) @ rot_y(np.deg2rad(75))
        pos = np.array([0.45 * r * np.cos(a), 0.45 * r * np.sin(a), 2 * body_h - 0.1 * r])
        parts.append(Part("ellipsoid", (0.12 * r, 0.25 * r, 0.55 * r), pos, R, green))
    parts.append(Part("cylinder", (0.12 * r, 0.3 * r), np.array([0.0, 0.0, 2 * body_h + 0.2 * r]), rgba=green))
    return Built(tuple(parts), (0.85, 0.08, 0.10, 1.0))


def _lego(d: dict[str, float]) -> Built:
    x, y, z = d["x"], d["y"], d["z"]
    pitch = y / 2.0
    stud_r, stud_h = 0.3 * pitch, 0.18 * z
    parts = [Part("box", (x / 2, y / 2, z / 2), np.array([0.0, 0.0, z / 2]))]
    nx = max(1, int(round(x / pitch)))
    for i in range(nx):
        for j in range(2):
            pos = np.array([(i + 0.5) * x / nx - x / 2, (j + 0.5) * pitch - y / 2, z + stud_h / 2])
            parts.append(Part("cylinder", (stud_r, stud_h / 2), pos))
    return Built(tuple(parts), (0.95, 0.80, 0.05, 1.0))


def _cube(d: dict[str, float]) -> Built:
    e = d["edge"]
    return Built((Part("box", (e / 2,) * 3, np.array([0.0, 0.0, e / 2])),), (0.1, 0.6, 0.2, 1.0))


def _box(d: dict[str, float]) -> Built:
    x, y, z = d["x"], d["y"], d["z"]
    return Built((Part("box", (x / 2, y / 2, z / 2), np.array([0.0, 0.0, z / 2])),), (0.55, 0.40, 0.25, 1.0))


def _cylinder(d: dict[str, float]) -> Built:
    r, h = d["radius"], d["height"]
    return Built((Part("cylinder", (r, h / 2), np.array([0.0, 0.0, h / 2])),), (0.3, 0.3, 0.35, 1.0))


_BUILDERS = {
    "mug": _mug,
    "cup": _cup,
    "tin": _tin,
    "bowl": _bowl,
    "ball": _ball,
    "strawberry": _strawberry,
    "lego": _lego,
    "cube": _cube,
    "box": _box,
    "cylinder": _cylinder,
}


def geometric_built(kind: str, dims: dict[str, float]) -> Built:
    """What the geometric ``kind`` (not a catalogue kind) with sizes ``dims`` [m] is built of."""
    return _BUILDERS[kind](dims)


def align_z(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose z column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def support_min_z(part: Part, R_world_obj: np.ndarray, p_world_obj: np.ndarray) -> float:
    """Lowest world z [m] of a part when the object is at pose (R_world_obj, p_world_obj)."""
    R = R_world_obj @ part.R
    c = R_world_obj @ part.pos + p_world_obj
    if part.type == "sphere":
        return float(c[2] - part.size[0])
    if part.type == "box":
        return float(c[2] - np.abs(R[2, :]) @ np.asarray(part.size[:3]))
    if part.type == "ellipsoid":
        return float(c[2] - np.linalg.norm(np.asarray(part.size[:3]) * R[2, :]))
    az = abs(R[2, 2])
    radius, half = part.size[0], part.size[1]
    if part.type == "cylinder":
        return float(c[2] - (half * az + radius * np.sqrt(max(0.0, 1.0 - az * az))))
    if part.type == "capsule":
        return float(c[2] - (half * az + radius))
    raise ValueError(f"unknown part type {part.type!r}")
