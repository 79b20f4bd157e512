"""The catalogue's kinds built to look like what they are (:mod:`apvlm.core.catalogue`).

Each kind collides as a few primitives (its :class:`~apvlm.world.sim.objects.Part` s, not drawn:
the planner checks contacts on every path sample) and is drawn as :class:`~apvlm.world.sim.objects.Detail`
geoms that collide with nothing: meshes turned from profiles (:mod:`apvlm.world.sim.meshes`) with
their surface displaced (a golf ball's dimples, a walnut's wrinkles, a screw's thread) and
textures made from arrays (:mod:`apvlm.world.sim.textures`), and small primitives (a die's
pips, a brick's studs). Everything lies inside the envelope of the kind's form
(:func:`apvlm.core.scene_rules.envelope`), in the object frame: z up, resting on z = 0.
Materials have no reflectance (the renderer's culling relies on it, :mod:`apvlm.world.sim.render`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import cv2
import numpy as np

from apvlm.core.geometry import rot_x, rot_y, rot_z
from apvlm.core.scene_rules import CRATE_LID_DEG
from apvlm.world.sim import textures as tx
from apvlm.world.sim.meshes import lathe, sphere_profile, transformed
from apvlm.world.sim.objects import Built, Detail, Look, Mesh, Part, geometric_built

__all__ = ["build_catalogue_kind"]

Rgba = tuple[float, float, float, float]


def _hidden(part: Part) -> Part:
    return Part(part.type, part.size, part.pos, part.R, part.rgba, visible=False)


def _mesh(look: str, mesh: Mesh) -> Detail:
    return Detail(look, mesh)


def _prim(look: str, type_: str, size: tuple[float, ...], pos, R=None) -> Detail:
    return Detail(look, None, type_, size, np.asarray(pos, dtype=float), np.eye(3) if R is None else np.asarray(R))


def _fibonacci(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    a = np.pi * (1.0 + 5**0.5) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(a), s * np.sin(a), z])


def _shade(rgba: Rgba, factor: float) -> Rgba:
    """``rgba`` darkened (``factor`` < 1) or lightened, opaque."""
    r, g, b = (min(1.0, c * factor) for c in rgba[:3])
    return (r, g, b, 1.0)


# -- contents ---------------------------------------------------------------------------------


def _golf_ball(d: dict[str, float], rgba: Rgba) -> Built:
    r = d["radius"]
    centres = _fibonacci(332)
    alpha = 0.085  # a dimple's angular radius [rad]: 1.8 mm on a golf ball
    depth = 0.012 * r

    def dimples(theta, v, points):
        n = points - np.array([0.0, 0.0, r])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        angle = np.arccos(np.clip((n @ centres.T).max(axis=1), -1.0, 1.0))
        return -depth * np.clip(1.0 - (angle / alpha) ** 2, 0.0, 1.0)

    mesh = lathe(*sphere_profile(r, 81), segments=128, displace=dimples, closed=True)
    look = Look("cover", rgba, specular=0.35, shininess=0.6)
    return Built(
        (_hidden(Part("sphere", (r,), np.array([0.0, 0.0, r]))),), rgba, details=(_mesh("cover", mesh),), looks=(look,)
    )


def _ping_pong_ball(d: dict[str, float], rgba: Rgba) -> Built:
    r = d["radius"]
    img = np.full((256, 256, 3), 255, np.uint8)
    img[126:130] = 232  # the seam round the equator
    for k in range(3):  # a printed star and a brand's word, three times round
        cx = int(256 * (k / 3 + 1 / 6))
        star = [
            (
                cx + int(14 * np.cos(a) * (1 if i % 2 == 0 else 0.45)),
                185 + int(14 * np.sin(a) * (1 if i % 2 == 0 else 0.45)),
            )
            for i, a in enumerate(np.linspace(0, 2 * np.pi, 11)[:-1] - np.pi / 2)
        ]
        cv2.fillPoly(img, [np.array(star, np.int32)], (30, 30, 30))
        cv2.putText(img, "***", (cx - 18, 222), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (30, 30, 30), 1, cv2.LINE_AA)
    mesh = lathe(*sphere_profile(r, 49), segments=64, closed=True)
    look = Look("shell", rgba, texture=img, specular=0.08, shininess=0.2)
    return Built(
        (_hidden(Part("sphere", (r,), np.array([0.0, 0.0, r]))),), rgba, details=(_mesh("shell", mesh),), looks=(look,)
    )


def _marble(d: dict[str, float], rgba: Rgba) -> Built:
    r = d["radius"]
    v, u = np.mgrid[0:128, 0:128] / 128
    swirl = 0.5 + 0.5 * np.sin(2 * np.pi * (3 * u + 2.0 * v) + 4.0 * tx.noise((128, 128), scale=24, seed=61))
    glass = np.array([0.85, 0.92, 0.95])
    img = np.clip(
        (swirl[..., None] ** 3 * np.asarray(rgba[:3]) + (1 - swirl[..., None] ** 3) * glass * 0.6) * 255, 0, 255
    ).astype(np.uint8)
    mesh = lathe(*sphere_profile(r, 33), segments=48, closed=True)
    look = Look("glass", (1.0, 1.0, 1.0, 1.0), texture=img, specular=1.0, shininess=1.0)
    return Built(
        (_hidden(Part("sphere", (r,), np.array([0.0, 0.0, r]))),), rgba, details=(_mesh("glass", mesh),), looks=(look,)
    )


def _strawberry(d: dict[str, float], rgba: Rgba) -> Built:
    r = d["radius"]
    height = 2.4 * r  # the berry, tip down, calyx up
    s = np.linspace(0.0, 1.0, 40)
    shape = s**0.55 * np.sqrt(np.clip(1.0 - s**5, 0.0, None))
    radii = r * shape / shape.max()
    radii[0] = radii[-1] = 0.0
    seeds = tx.seeded(256, rgb=rgba, seed_rgb=(0.95, 0.82, 0.35), rows=11, per_row=14, radius=0.17)

    def pits(theta, v, points):  # each seed sits in a shallow pit
        rows, per_row = 11, 14
        row = np.floor(v * rows)
        cu = (theta / (2 * np.pi) * per_row + 0.5 * (row % 2)) % 1.0 - 0.5
        cv = (v * rows) % 1.0 - 0.5
        dist = np.hypot(cu * 0.4, cv)
        return -0.03 * r * np.clip(1.0 - dist / 0.3, 0.0, 1.0) * np.sin(np.pi * v)

    body = lathe(radii, height * s, segments=56, displace=pits, closed=True)
    green = (0.18, 0.50, 0.12, 1.0)
    details = [_mesh("skin", body)]
    for k in range(6):
        a = 2 * np.pi * k / 6
        R = rot_z(a) @ rot_y(np.deg2rad(75))
        pos = np.array([0.45 * r * np.cos(a), 0.45 * r * np.sin(a), height - 0.05 * r])
        details.append(_prim("calyx", "ellipsoid", (0.10 * r, 0.24 * r, 0.52 * r), pos, R))
    details.append(_prim("calyx", "cylinder", (0.09 * r, 0.28 * r), [0.0, 0.0, height + 0.25 * r]))
    looks = (
        Look("skin", (1.0, 1.0, 1.0, 1.0), texture=seeds, specular=0.6, shininess=0.7),
        Look("calyx", green, specular=0.1),
    )
    collision = Part("ellipsoid", (r, r, 0.5 * height), np.array([0.0, 0.0, 0.5 * height]))
    return Built((_hidden(collision),), rgba, details=tuple(details), looks=looks)


def _lego_brick(d: dict[str, float], rgba: Rgba) -> Built:
    x, y, z = d["x"], d["y"], d["z"]
    pitch = y / 2.0
    stud_r, stud_h = 0.3 * pitch, 0.18 * z
    nx = max(1, int(round(x / pitch)))
    details = [_prim("plastic", "box", (x / 2, y / 2, z / 2), [0.0, 0.0, z / 2])]
    for i, j in itertools.product(range(nx), range(2)):
        px, py = (i + 0.5) * x / nx - x / 2, (j + 0.5) * pitch - y / 2
        details.append(_prim("plastic", "cylinder", (stud_r, 0.48 * stud_h), [px, py, z + 0.48 * stud_h]))
        # the maker's name moulded on each stud: a slightly darker disc standing on its top
        details.append(_prim("logo", "cylinder", (0.62 * stud_r, 0.02 * stud_h), [px, py, z + 0.98 * stud_h]))
    # the seams between the brick's wall and its top, as moulding leaves them
    for sy in (-1, 1):
        details.append(_prim("seam", "box", (x / 2, 0.004 * y, 0.004 * z), [0.0, sy * 0.494 * y, 0.97 * z]))
    looks = (
        Look("plastic", rgba, specular=0.7, shininess=0.8),
        Look("logo", _shade(rgba, 0.8), specular=0.7, shininess=0.8),
        Look("seam", _shade(rgba, 0.6), specular=0.2),
    )
    collision = Part("box", (x / 2, y / 2, z / 2), np.array([0.0, 0.0, z / 2]))
    return Built((_hidden(collision),), rgba, details=tuple(details), looks=looks)


_PIPS = {
    1: [(0, 0)],
    2: [(-1, -1), (1, 1)],
    3: [(-1, -1), (0, 0), (1, 1)],
    4: [(-1, -1), (-1, 1), (1, -1), (1, 1)],
    5: [(-1, -1), (-1, 1), (0, 0), (1, -1), (1, 1)],
    6: [(-1, -1), (-1, 0), (-1, 1), (1, -1), (1, 0), (1, 1)],
}


def _die(d: dict[str, float], rgba: Rgba) -> Built:
    e = d["edge"]
    half = 0.485 * e  # the body, a little inside the envelope, so that the pips stand on it and not out
    details = [_prim("body", "box", (half, half, half), [0.0, 0.0, e / 2])]
    # faces by their outward normal: 1 up, 6 down, 2 and 5, 3 and 4 opposite
    faces = {
        1: rot_x(0.0),
        6: rot_x(np.pi),
        2: rot_y(np.pi / 2),
        5: rot_y(-np.pi / 2),
        3: rot_x(-np.pi / 2),
        4: rot_x(np.pi / 2),
    }
    pip_r, pip_half, step = 0.095 * e, 0.012 * e, 0.25 * e
    for count, R in faces.items():
        for a, b in _PIPS[count]:
            local = np.array([a * step, b * step, half - pip_half + 0.008 * e])
            details.append(_prim("pip", "cylinder", (pip_r, pip_half), R @ local + [0.0, 0.0, e / 2], R))
    ink = (0.05, 0.05, 0.05, 1.0) if sum(rgba[:3]) > 1.5 else (0.97, 0.97, 0.97, 1.0)
    looks = (Look("body", rgba, specular=0.5, shininess=0.7), Look("pip", ink, specular=0.3))
    collision = Part("box", (e / 2,) * 3, np.array([0.0, 0.0, e / 2]))
    return Built((_hidden(collision),), rgba, details=tuple(details), looks=looks)


def _coin(d: dict[str, float], rgba: Rgba) -> Built:
    R_, h = d["radius"], d["height"]
    r = np.array([0.0, R_ * 0.999, R_, R_, 0.88 * R_, 0.84 * R_, 0.0])
    z = np.array([0.0, 0.0, 0.05 * h, h, h, 0.82 * h, 0.82 * h])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    edge = (arc[2] / arc[-1], arc[3] / arc[-1])
    face = arc[5] / arc[-1]
    r = np.interp(np.linspace(0, arc[-1], 30), arc, r)
    z = np.interp(np.linspace(0, arc[-1], 30), arc, z)

    def relief(theta, v, points):
        reeds = np.where((v > edge[0]) & (v < edge[1]), -0.012 * R_ * (0.5 + 0.5 * np.sin(theta * 150)), 0.0)
        rho = np.hypot(points[:, 0], points[:, 1]) / R_
        motif = 0.5 + 0.5 * np.cos(5 * theta + 8 * rho)  # a five-fold relief on the face
        raised = np.where((v > face) & (rho < 0.7), -0.12 * h * motif * (1 - rho / 0.7), 0.0)  # normal points up
        return reeds + raised

    mesh = lathe(r, z, segments=180, displace=relief)
    img = tx.printed_band(128, base=(1, 1, 1), ink=(0.75, 0.75, 0.75), band=(face - 0.12, face - 0.02), pattern="dots")
    look = Look("metal", rgba, texture=img, specular=0.9, shininess=0.85)
    collision = Part("cylinder", (R_, h / 2), np.array([0.0, 0.0, h / 2]))
    return Built((_hidden(collision),), rgba, details=(_mesh("metal", mesh),), looks=(look,))


def _key(d: dict[str, float], rgba: Rgba) -> Built:
    x, y, z = d["x"], d["y"], d["z"]
    bow_r = 0.5 * y
    bow = transformed(
        lathe(np.array([0.3 * bow_r, bow_r, bow_r, 0.3 * bow_r, 0.3 * bow_r]), np.array([0, 0, z, z, 0]), segments=48),
        np.eye(3),
        [-x / 2 + bow_r, 0.0, 0.0],
    )
    blade_len = x - 1.8 * bow_r
    blade_y = 0.34 * y
    cx = x / 2 - blade_len / 2
    details = [_mesh("metal", bow), _prim("metal", "box", (blade_len / 2, blade_y / 2, 0.45 * z), [cx, 0.0, 0.45 * z])]
    # the shoulder by the bow, and the cut teeth below the blade
    details.append(
        _prim("metal", "box", (0.04 * x, 0.30 * y, 0.45 * z), [cx - blade_len / 2 + 0.04 * x, 0.0, 0.45 * z])
    )
    for k, depth in enumerate((0.10, 0.16, 0.07, 0.13, 0.09)):
        tooth_x = cx - 0.3 * blade_len + k * 0.14 * blade_len
        details.append(
            _prim(
                "metal",
                "box",
                (0.05 * blade_len, depth * y / 2, 0.45 * z),
                [tooth_x, -blade_y / 2 - depth * y / 2, 0.45 * z],
            )
        )
    details.append(
        _prim("groove", "box", (0.42 * blade_len, 0.05 * y, 0.05 * z), [cx + 0.04 * blade_len, 0.04 * y, 0.9 * z])
    )
    looks = (Look("metal", rgba, specular=0.9, shininess=0.8), Look("groove", _shade(rgba, 0.5), specular=0.3))
    collision = Part("box", (x / 2, y / 2, z / 2), np.array([0.0, 0.0, z / 2]))
    return Built((_hidden(collision),), rgba, details=tuple(details), looks=looks)


def _lying(mesh: Mesh, length: float, radius: float) -> Mesh:
    """A mesh turned about its axis z from 0 to ``length`` to lie along x, centred, on the table."""
    return transformed(mesh, rot_y(np.pi / 2), [-length / 2, 0.0, radius])


def _aa_battery(d: dict[str, float], rgba: Rgba) -> Built:
    length, rad = d["x"], 0.5 * d["y"]
    nub = 0.03 * length
    body = length - nub
    r = np.array([0.0, 0.92 * rad, rad, rad, 0.92 * rad, 0.35 * rad, 0.33 * rad, 0.0])
    z = np.array([0.0, 0.0, 0.012 * body, 0.988 * body, body, body, length, length])
    mesh = _lying(lathe(r, z, segments=48), length, rad)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))]) / np.sum(
        np.hypot(np.diff(r), np.diff(z))
    )
    h = 256
    img = np.zeros((h, h, 3), np.uint8)
    img[:] = (np.asarray(rgba[:3]) * 255).astype(np.uint8)
    lo, hi = int(arc[2] * h), int(arc[3] * h)
    img[: lo + 1] = img[hi:] = 200  # the steel ends
    img[lo + int(0.72 * (hi - lo)) : hi] = (200, 120, 50)  # the copper band at the + end
    label = np.zeros((64, hi - lo, 3), np.uint8)
    cv2.putText(label, "AA 1.5V  +", (4, 44), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (235, 235, 235), 2, cv2.LINE_AA)
    text = np.transpose(label, (1, 0, 2))  # the text runs along the battery
    for u0 in (40, 168):
        region = img[lo:hi, u0 : u0 + 64]
        img[lo:hi, u0 : u0 + 64] = np.where(text.max(axis=2, keepdims=True) > 0, text, region)
    look = Look("wrapper", (1.0, 1.0, 1.0, 1.0), texture=img, specular=0.5, shininess=0.6)
    collision = Part("cylinder", (rad, length / 2), np.array([0.0, 0.0, rad]), rot_y(np.pi / 2))
    return Built((_hidden(collision),), rgba, details=(_mesh("wrapper", mesh),), looks=(look,))


def _eraser(d: dict[str, float], rgba: Rgba) -> Built:
    x, y, z = d["x"], d["y"], d["z"]
    # the rubber block, a printed paper sleeve round its middle a little proud of it, and a white
    # stripe on the sleeve a hair prouder still (the sleeve's edge is the envelope's)
    details = (
        _prim("rubber", "box", (x / 2, 0.46 * y, 0.46 * z), [0.0, 0.0, 0.46 * z]),
        _prim("sleeve", "box", (0.28 * x, 0.49 * y, 0.49 * z), [0.06 * x, 0.0, 0.49 * z]),
        _prim("stripe", "box", (0.05 * x, 0.5 * y, 0.5 * z), [0.06 * x, 0.0, 0.5 * z]),
    )
    looks = (
        Look("rubber", rgba, specular=0.05, shininess=0.1),
        Look("sleeve", (0.12, 0.30, 0.72, 1.0), specular=0.3),
        Look("stripe", (0.95, 0.95, 0.95, 1.0), specular=0.3),
    )
    collision = Part("box", (x / 2, y / 2, z / 2), np.array([0.0, 0.0, z / 2]))
    return Built((_hidden(collision),), rgba, details=details, looks=looks)


def _walnut(d: dict[str, float], rgba: Rgba) -> Built:
    rad, h = d["radius"], d["height"]
    base = 0.93 * rad
    s = np.linspace(0.0, 1.0, 64)
    phi = np.pi * s
    radii = base * np.sin(phi) * (1.0 - 0.12 * s**3)
    zs = 0.04 * h + 0.46 * h * (1.0 - np.cos(phi))  # room for the seam's ridge at the poles
    radii[0] = radii[-1] = 0.0
    rng = np.random.default_rng(71)
    waves = rng.normal(size=(14, 3))
    waves *= (2 * np.pi / (0.004 + 0.004 * rng.uniform(size=(14, 1)))) / np.linalg.norm(waves, axis=1, keepdims=True)
    phases = rng.uniform(0, 2 * np.pi, 14)

    def wrinkles(theta, v, points):
        f = np.sin(points @ waves.T + phases).sum(axis=1) / np.sqrt(14)
        crease = -0.05 * rad * np.exp(-(f**2) / 0.15)  # furrows where the waves cancel
        seam = 0.06 * rad * np.exp(-((points[:, 1] / (0.05 * rad)) ** 2))  # the ridge where the halves meet
        return (crease + seam) * np.sin(np.pi * v) ** 0.5

    mesh = lathe(radii, zs, segments=96, displace=wrinkles, closed=True)
    img = tx.tinted(0.8 + 0.3 * tx.noise((128, 128), scale=6, seed=72), (1.0, 1.0, 1.0))
    look = Look("shell", rgba, texture=img, specular=0.1, shininess=0.2)
    collision = Part("ellipsoid", (base, base, h / 2), np.array([0.0, 0.0, h / 2]))
    return Built((_hidden(collision),), rgba, details=(_mesh("shell", mesh),), looks=(look,))


def _screw(d: dict[str, float], rgba: Rgba) -> Built:
    length, head = d["x"], 0.5 * d["y"]
    shank = 0.52 * head
    crest = 0.2 * head
    pitch = 0.04 * length
    face = 0.004 * length  # the head's face, set back for the slot to show in front of it
    a = np.concatenate(
        [[face, face, 0.04 * length, 0.12 * length], np.linspace(0.13 * length, 0.86 * length, 150), [length]]
    )
    r = np.concatenate([[0.0, head, head, shank], np.full(150, shank), [0.0]])
    r[-2] = shank

    def thread(theta, v, points):
        axial = points[:, 2]
        on = (axial > 0.15 * length) & (axial < 0.97 * length)
        phase = (axial / pitch - theta / (2 * np.pi)) % 1.0
        taper = np.clip((length - axial) / (0.14 * length), 0.0, 1.0)
        return np.where(on, crest * (1.0 - 2.0 * np.abs(phase - 0.5)) * taper, 0.0)

    body = lathe(r, a, segments=40, displace=thread)
    tip = np.linspace(0.86 * length, length, 12)
    point = lathe(shank * (length - tip) / (0.14 * length), tip, segments=40)
    details = [_mesh("metal", _lying(body, length, head)), _mesh("metal", _lying(point, length, head))]
    for angle in (0.0, np.pi / 2):  # the cross slot in the head, on its -x face
        R = rot_x(angle)
        details.append(
            _prim(
                "slot", "box", (0.003 * length, 0.75 * head, 0.12 * head), [-length / 2 + 0.003 * length, 0.0, head], R
            )
        )
    looks = (Look("metal", rgba, specular=0.9, shininess=0.8), Look("slot", _shade(rgba, 0.25), specular=0.1))
    collision = Part("cylinder", (head, length / 2), np.array([0.0, 0.0, head]), rot_y(np.pi / 2))
    return Built((_hidden(collision),), rgba, details=tuple(details), looks=looks)


# -- containers ---------------------------------------------------------------------------------


def _profile(points: list[tuple[float, float]], n: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A polyline (r, z) resampled to ``n`` points evenly along it; and each corner's v in [0, 1]."""
    r, z = np.array(points, dtype=float).T
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    s = np.unique(np.concatenate([np.linspace(0.0, arc[-1], n), arc]))
    return np.interp(s, arc, r), np.interp(s, arc, z), arc / arc[-1]


def _vessel(
    outer: list[tuple[float, float]], inner: list[tuple[float, float]], *, displace=None, segments: int = 64
) -> tuple[Mesh, np.ndarray]:
    """A vessel's mesh: up its outside (from the axis), over the rim, down its inside to the axis."""
    r, z, corners = _profile(outer + inner)
    return lathe(r, z, segments=segments, displace=displace, closed=True), corners


def _walls(d: dict[str, float], kind: str) -> list[Part]:
    """The geometric ``kind``'s parts of the same size, not drawn: the vessel's collision walls."""
    return [_hidden(p) for p in geometric_built(kind, d).parts]


def _coffee_mug(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    floor = 1.5 * t
    outer = [(0.0, 0.0), (r - 0.003, 0.0), (r, 0.003), (r, h - 0.5 * t)]
    inner = [(r - 0.5 * t, h), (r - t, h - 0.5 * t), (r - t, floor + 0.002), (r - t - 0.002, floor), (0.0, floor)]
    mesh, corners = _vessel(outer, inner)
    ink = (0.95, 0.95, 0.92) if sum(rgba[:3]) < 1.5 else (0.15, 0.25, 0.55)
    band = (corners[2] + 0.45 * (corners[3] - corners[2]), corners[2] + 0.75 * (corners[3] - corners[2]))
    img = tx.printed_band(256, base=rgba, ink=ink, band=band, pattern="stripes", speckle=0.03)
    details = [_mesh("glaze", mesh)]
    walls = _walls(d, "mug")
    for part in walls:
        if part.type == "capsule":  # the handle, in the glaze
            details.append(_prim("handle", "capsule", part.size, part.pos, part.R))
    looks = (
        Look("glaze", (1.0, 1.0, 1.0, 1.0), texture=img, specular=0.7, shininess=0.9),
        Look("handle", rgba, specular=0.7, shininess=0.9),
    )
    return Built(tuple(walls), rgba, details=tuple(details), looks=looks)


def _paper_cup(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    rb, floor = 0.78 * r, 1.5 * t
    outer = [(0.0, 0.004), (rb - 0.001, 0.004), (rb, 0.0), (r - 0.0005, h - 0.003), (r + 0.0008, h - 0.0015)]
    inner = [(r, h), (r - t, h - 0.002), (rb - t, floor), (0.0, floor)]
    mesh, corners = _vessel(outer, inner)
    band = (corners[2] + 0.35 * (corners[3] - corners[2]), corners[2] + 0.8 * (corners[3] - corners[2]))
    ink = (0.10, 0.45, 0.40) if rgba[0] > 0.9 else (0.95, 0.93, 0.88)
    img = tx.printed_band(256, base=rgba, ink=ink, band=band, pattern="waves", speckle=0.06)
    img[:, 20:22] = (img[:, 20:22] * 0.8).astype(np.uint8)  # the glued seam up the side
    look = Look("paper", (1.0, 1.0, 1.0, 1.0), texture=img, specular=0.05, shininess=0.1)
    return Built(tuple(_walls(d, "cup")), rgba, details=(_mesh("paper", mesh),), looks=(look,))


def _plastic_cup(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    rb, floor = 0.78 * r, 1.5 * t
    rings = np.array([0.12, 0.2, 0.62, 0.7, 0.85])  # heights of the ridges, as fractions of the wall

    def ridges(theta, v, points):
        frac = points[:, 2] / h
        bump = np.exp(-(((frac[:, None] - rings[None]) / 0.012) ** 2)).sum(axis=1)
        outside = np.hypot(points[:, 0], points[:, 1]) > rb + (r - rb) * frac - 0.5 * t
        return np.where(outside & (frac < 0.95), 0.6 * t * np.clip(bump, 0, 1), 0.0)

    outer_mesh, _ = _vessel(
        [(0.0, 0.0), (rb, 0.0), (r, h - 0.002), (r + 0.0005, h)], [(r - 0.4 * t, h)], displace=ridges
    )
    inner = lathe(
        *_profile([(r - 0.4 * t, h), (r - t, h - 0.001), (rb - t, floor), (0.0, floor)])[:2], segments=64, closed=True
    )
    looks = (
        Look("outside", rgba, specular=0.8, shininess=0.8),
        Look("inside", (0.96, 0.96, 0.95, 1.0), specular=0.5, shininess=0.6),
    )
    return Built(
        tuple(_walls(d, "cup")), rgba, details=(_mesh("outside", outer_mesh), _mesh("inside", inner)), looks=looks
    )


def _tin_can(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    floor = 2 * t
    beads = np.linspace(0.25, 0.8, 6)

    def beaded(theta, v, points):
        frac = points[:, 2] / h
        groove = np.exp(-(((frac[:, None] - beads[None]) / 0.01) ** 2)).sum(axis=1)
        outside = np.hypot(points[:, 0], points[:, 1]) > r - 0.6 * t
        return np.where(outside & (frac > 0.05) & (frac < 0.95), -0.5 * t * np.clip(groove, 0, 1), 0.0)

    outer = [
        (0.0, 0.002),
        (r - 0.002, 0.002),
        (r + 0.001, 0.0),
        (r + 0.001, 0.004),
        (r, 0.006),
        (r, h - 0.004),
        (r + 0.001, h - 0.002),
    ]
    inner = [(r + 0.001, h), (r - t, h - 0.001), (r - t, floor), (0.0, floor)]
    mesh, _ = _vessel(outer, inner, displace=beaded, segments=72)
    look = Look(
        "aluminium", (1.0, 1.0, 1.0, 1.0), texture=tx.brushed_metal(256, rgb=rgba), specular=0.9, shininess=0.75
    )
    return Built(tuple(_walls(d, "tin")), rgba, specular=0.9, details=(_mesh("aluminium", mesh),), looks=(look,))


def _cereal_bowl(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    rb, floor = 0.45 * r, 1.5 * t
    s = np.linspace(0.0, 1.0, 24)
    curve = [(rb + (r - rb) * np.sin(0.5 * np.pi * q) ** 0.8, 0.006 + (h - 0.006) * q) for q in s]
    outer = [(0.0, 0.004), (rb - 0.004, 0.004), (rb - 0.003, 0.0), (rb, 0.0), *curve]
    inner_curve = [(max(rb - t, rr - t), max(floor, zz - 0.2 * t)) for rr, zz in reversed(curve)]
    mesh, corners = _vessel(outer, [(r - 0.5 * t, h + 0.5 * t), *inner_curve, (0.0, floor)], segments=72)
    v_rim = corners[3 + len(curve)]  # the outside's top
    ink = (0.15, 0.30, 0.65) if sum(rgba[:3]) > 1.5 else (0.95, 0.95, 0.92)
    img = tx.printed_band(256, base=rgba, ink=ink, band=(v_rim - 0.035, v_rim + 0.015), pattern="solid", speckle=0.03)
    look = Look("glaze", (1.0, 1.0, 1.0, 1.0), texture=img, specular=0.7, shininess=0.9)
    return Built(tuple(_walls(d, "bowl")), rgba, details=(_mesh("glaze", mesh),), looks=(look,))


def _glass_jar(d: dict[str, float], rgba: Rgba) -> Built:
    r, h, t = d["radius"], d["height"], d["wall"]
    floor = 2 * t
    neck = 0.86 * r
    shoulder = h - 0.02

    def thread(theta, v, points):
        zz = points[:, 2]
        on = (zz > shoulder + 0.006) & (zz < h - 0.002) & (np.hypot(points[:, 0], points[:, 1]) > neck - 0.6 * t)
        phase = (zz / 0.004 - theta / (2 * np.pi)) % 1.0
        return np.where(on, 0.8 * t * np.clip(1.0 - 4.0 * np.abs(phase - 0.5), 0.0, 1.0), 0.0)

    outer = [(0.0, 0.0), (r - 0.004, 0.0), (r, 0.004), (r, shoulder - 0.006), (neck, shoulder + 0.004), (neck, h)]
    inner = [(neck - t, h), (neck - t, shoulder + 0.004), (r - t, shoulder - 0.008), (r - t, floor), (0.0, floor)]
    mesh, _ = _vessel(outer, inner, displace=thread, segments=72)
    look = Look("glass", rgba, specular=1.0, shininess=1.0)
    return Built(tuple(_walls(d, "tin")), rgba, specular=1.0, details=(_mesh("glass", mesh),), looks=(look,))


def _lidded_box(d: dict[str, float], rgba: Rgba) -> Built:
    x, y, z, t = d["x"], d["y"], d["z"], d["wall"]
    floor = 1.5 * t
    parts = [
        Part("box", (x / 2, y / 2, floor / 2), np.array([0.0, 0.0, floor / 2])),
        Part("box", (t / 2, y / 2, z / 2), np.array([x / 2 - t / 2, 0.0, z / 2])),
        Part("box", (t / 2, y / 2, z / 2), np.array([-x / 2 + t / 2, 0.0, z / 2])),
        Part("box", (x / 2 - t, t / 2, z / 2), np.array([0.0, y / 2 - t / 2, z / 2])),
        Part("box", (x / 2 - t, t / 2, z / 2), np.array([0.0, -y / 2 + t / 2, z / 2])),
    ]
    lid_angle = np.deg2rad(CRATE_LID_DEG)
    R = rot_x(lid_angle)  # turned up about the hinge on the -y top edge
    hinge = np.array([0.0, -y / 2 + t, z])  # set in by a wall, so that the open lid's edge stays over the box
    lid = y - t
    parts.append(Part("box", (x / 2, lid / 2, t / 2), hinge + R @ np.array([0.0, lid / 2, t / 2]), R))
    details = [
        _prim("tape", "box", (0.12 * x, lid / 2 - 0.0005, 0.0002), hinge + R @ np.array([0.0, lid / 2, t + 0.0002]), R),
        _prim("flap", "box", (x / 2 - t, 0.001, 0.0004), [0.0, y / 2 - t, z - 0.0004]),
        _prim("flap", "box", (x / 2 - t, 0.001, 0.0004), [0.0, -y / 2 + t, z - 0.0004]),
    ]
    looks = (
        Look("tape", (0.80, 0.66, 0.42, 1.0), specular=0.6, shininess=0.6),
        Look("flap", _shade(rgba, 0.7), specular=0.05),
    )
    return Built(tuple(parts), rgba, specular=0.05, details=tuple(details), looks=looks)


_BUILDERS: dict[str, Callable[[dict[str, float], Rgba], Built]] = {
    "golf_ball": _golf_ball,
    "ping_pong_ball": _ping_pong_ball,
    "marble": _marble,
    "ripe_strawberry": _strawberry,
    "lego_brick": _lego_brick,
    "die": _die,
    "coin": _coin,
    "key": _key,
    "aa_battery": _aa_battery,
    "eraser": _eraser,
    "walnut": _walnut,
    "screw": _screw,
    "coffee_mug": _coffee_mug,
    "paper_cup": _paper_cup,
    "plastic_cup": _plastic_cup,
    "tin_can": _tin_can,
    "cereal_bowl": _cereal_bowl,
    "glass_jar": _glass_jar,
    "lidded_box": _lidded_box,
}


def build_catalogue_kind(kind: str, dims: dict[str, float], rgba: Rgba) -> Built:
    """The parts and the look of the catalogue ``kind`` with sizes ``dims`` [m] in the colour ``rgba``."""
    return _BUILDERS[kind](dims, rgba)
