"""Triangle meshes made from numpy arrays: surfaces of revolution, with their surface displaced.

Most things on a table top are round about an axis (a ball, a berry, a mug, a screw), so one
builder serves them: :func:`lathe` turns a profile (radius over height) about the object's z
axis, and an optional displacement moves each vertex along the profile's normal (a golf ball's
dimples, a walnut's wrinkles, a screw's thread). Texture coordinates run once round (u) and
once along the profile (v), so a texture wraps the surface as a label wraps a can.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from apvlm.world.sim.objects import Mesh

__all__ = ["lathe", "sphere_profile", "transformed"]

Displacement = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""(theta (n,), v (n,), points (n, 3)) -> (n,) offset [m] along the outward normal."""


def lathe(
    r: np.ndarray, z: np.ndarray, *, segments: int = 48, displace: Displacement | None = None, closed: bool = False
) -> Mesh:
    """The surface of revolution of the profile (``r``, ``z``) about the z axis.

    Args:
        r: (k,) radii of the profile's points [m], from its start to its end.
        z: (k,) their heights [m].
        segments: Faces round the axis.
        displace: Moves each vertex along the surface normal (see :data:`Displacement`).
        closed: Whether the profile runs from the axis to the axis (a ball's, a berry's): its
            end rings collapse onto the axis, and their faces are left out where they vanish.

    Returns:
        The mesh, its faces counter-clockwise seen from the side the profile's normal points to
        (outward for a profile running up the outside of a shape).
    """
    r, z = np.asarray(r, dtype=float), np.asarray(z, dtype=float)
    k = len(r)
    theta = np.linspace(0.0, 2.0 * np.pi, segments + 1)  # the seam's column twice, for the texture
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
    v = arc / arc[-1]
    # the profile's normal in the (r, z) plane: its tangent turned by -90 degrees
    dr, dz = np.gradient(r, arc), np.gradient(z, arc)
    nr, nz = dz, -dr
    norm = np.hypot(nr, nz)
    nr, nz = nr / norm, nz / norm
    tt, ii = np.meshgrid(theta, np.arange(k))  # (k, segments + 1)
    cos, sin = np.cos(tt), np.sin(tt)
    points = np.stack([r[ii] * cos, r[ii] * sin, z[ii]], axis=-1)
    if displace is not None:
        flat = points.reshape(-1, 3)
        offset = displace(tt.ravel(), v[ii].ravel(), flat).reshape(tt.shape)
        normal = np.stack([nr[ii] * cos, nr[ii] * sin, nz[ii]], axis=-1)
        points = points + offset[..., None] * normal
    vertices = points.reshape(-1, 3)
    texcoords = np.column_stack([(tt / (2.0 * np.pi)).ravel(), v[ii].ravel()])
    cols = segments + 1
    a = (np.arange(k - 1)[:, None] * cols + np.arange(segments)[None]).ravel()
    b, c = a + 1, a + cols
    d = c + 1
    # round the axis counter-clockwise, then along the profile: both triangles face its normal
    lower = np.column_stack([a, b, d])
    upper = np.column_stack([a, d, c])
    faces = np.vstack([lower, upper])
    if closed:
        row = faces // cols
        at_start = (row.min(axis=1) == 0) & (r[0] < 1e-9)
        at_end = (row.max(axis=1) == k - 1) & (r[-1] < 1e-9)
        # a triangle with two vertices on a collapsed ring has no area
        degenerate = np.zeros(len(faces), dtype=bool)
        for ring, hit in ((0, at_start), (k - 1, at_end)):
            on = (row == ring).sum(axis=1) >= 2
            degenerate |= hit & on
        faces = faces[~degenerate]
    return Mesh(vertices, faces.astype(np.int32), texcoords)


def sphere_profile(radius: float, rings: int, *, centre_z: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The profile of a sphere of ``radius`` from its south to its north pole: (r, z) of ``rings`` points.

    Args:
        radius: [m].
        rings: Points on the profile.
        centre_z: The centre's height [m]; default ``radius`` (resting on z = 0).
    """
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, rings)
    centre = radius if centre_z is None else centre_z
    return np.maximum(radius * np.cos(phi), 0.0) * (np.abs(np.cos(phi)) > 1e-12), centre + radius * np.sin(phi)


def transformed(mesh: Mesh, R: np.ndarray, p: np.ndarray | Sequence[float]) -> Mesh:
    """``mesh`` turned by ``R`` (3, 3) and moved by ``p`` (3,) [m]."""
    return Mesh(mesh.vertices @ np.asarray(R).T + np.asarray(p), mesh.faces, mesh.texcoords)
