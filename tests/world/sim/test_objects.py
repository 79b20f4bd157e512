"""Every kind's parts and drawn details lie inside its envelope, the one the scene checks and placement use."""

from __future__ import annotations

import numpy as np
import pytest

from apvlm.core.catalogue import CATALOGUE
from apvlm.core.scene import OBJECT_KINDS, SIZE_DEFAULTS
from apvlm.core.scene_rules import envelope
from apvlm.world.sim.objects import Detail, Part
from apvlm.world.sim.shapes import make_shape


def _surface(part: Part | Detail) -> np.ndarray:
    """Points (n, 3) on a part's or a detail's surface, in the object frame (dense enough to find its extremes)."""
    if isinstance(part, Detail) and part.mesh is not None:
        return part.mesh.vertices
    u = np.linspace(0.0, 2.0 * np.pi, 73)
    v = np.linspace(-np.pi / 2, np.pi / 2, 37)
    uu, vv = (a.ravel() for a in np.meshgrid(u, v))
    sphere = np.column_stack([np.cos(vv) * np.cos(uu), np.cos(vv) * np.sin(uu), np.sin(vv)])
    size = np.asarray(part.size)
    if part.type == "box":
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size[:3]
    elif part.type in ("sphere", "ellipsoid"):
        local = sphere * (size[0] if part.type == "sphere" else size[:3])
    else:  # cylinder, capsule: radius, half length
        ring = np.column_stack([np.cos(u), np.sin(u)]) * size[0]
        local = np.vstack([np.column_stack([ring, np.full(len(u), z)]) for z in (-size[1], size[1])])
        if part.type == "capsule":
            local = np.vstack([sphere * size[0] + [0, 0, z] for z in (-size[1], size[1])])
    return local @ np.asarray(part.R).T + part.pos


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = points[:, None, :] - polygon[None]
    return np.all(edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0] >= -1e-9, axis=1)


@pytest.mark.parametrize("kind", OBJECT_KINDS)
@pytest.mark.parametrize("scale", [1.0, 0.5, 2.5])
def test_the_parts_of_every_kind_lie_in_its_envelope(kind, scale):
    dims = {k: v * scale for k, v in SIZE_DEFAULTS[kind].items()}
    env = envelope(kind, dims)
    shape = make_shape(kind, dims)
    points = np.vstack([_surface(p) for p in (*shape.parts, *shape.details)])
    # the strawberry's inner body dips 2 % of its height below its base (placement rests the
    # lowest point on the table either way)
    assert points[:, 2].min() >= -0.03 * env.height and points[:, 2].max() <= env.top + 1e-9
    assert _inside(points[:, :2], env.outline).all(), f"{kind}: a part leaves the outline"
    assert shape.half_height == 0.5 * env.height and shape.footprint_radius == env.radius
    if env.cavity_floor is not None:  # the floor (a disc, or a box) ends where the cavity begins
        assert shape.cavity_floor == env.cavity_floor and shape.inner_radius == env.cavity_radius
        tops = [
            p.pos[2] + p.size[1 if p.type == "cylinder" else 2] for p in shape.parts if p.type in ("cylinder", "box")
        ]
        assert max(tops) >= env.cavity_floor


@pytest.mark.parametrize("kind", [k for k in OBJECT_KINDS if k in CATALOGUE])
def test_a_catalogue_kind_collides_as_hidden_primitives_and_is_drawn_in_its_details(kind):
    shape = make_shape(kind, SIZE_DEFAULTS[kind])
    assert shape.details and len(shape.parts) <= 65  # as few as the geometric kinds' (a bowl's 65)
    assert {d.look for d in shape.details} <= {look.name for look in shape.looks}
    for look in shape.looks:
        assert look.texture is None or (look.texture.dtype == np.uint8 and look.texture.shape[2] == 3)
    if CATALOGUE[kind].role == "content":  # drawn only by its details, so nothing flat shows through
        assert not any(p.visible for p in shape.parts)
    for detail in shape.details:
        if detail.mesh is not None:
            mesh = detail.mesh
            assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
            assert mesh.texcoords is None or mesh.texcoords.shape == (len(mesh.vertices), 2)


def test_the_same_kind_is_built_the_same_every_time():
    a, b = make_shape("golf_ball", SIZE_DEFAULTS["golf_ball"]), make_shape("golf_ball", SIZE_DEFAULTS["golf_ball"])
    assert all(np.array_equal(x.mesh.vertices, y.mesh.vertices) for x, y in zip(a.details, b.details, strict=True))
    c, d = make_shape("walnut", SIZE_DEFAULTS["walnut"]), make_shape("walnut", SIZE_DEFAULTS["walnut"])
    assert np.array_equal(c.looks[0].texture, d.looks[0].texture)
