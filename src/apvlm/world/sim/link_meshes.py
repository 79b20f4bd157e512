"""The arm's links the wrist camera does not ride on, drawn with a tenth of their triangles.

The Menagerie arms' visual meshes are fine-grained: the Panda's links are 135k triangles, the
UR5e's 122k, franky-sim's FR3 241k. On llvmpipe each of them costs time: a renderer uploads them
all when it is made (most of a warm world's build) and every view that shows the arm draws them.
The wrist camera rides on the flange body, so the parts of the arm it sees from close up are that
body and what hangs from it (the hand and its fingers; the UR's last link): those keep every
triangle. The links before it are seen from afar if at all (the wrist view rarely shows them; the
episode page's free views do).
Their visual meshes are simplified by quadric edge collapse (``fast_simplification``) to
:data:`KEEP_FRACTION` of their triangles, each within a few millimetres of the original (one that
strays more is left whole). Left as they are: collision meshes, meshes a collision geom or the
flange's bodies also use, the meshes of links whose mass the compiler takes from their geoms, and
meshes of fewer than :data:`MIN_FACES` triangles. Contacts, masses and planning are those of the
full model.
"""

from __future__ import annotations

from pathlib import Path

import fast_simplification
import mujoco
import numpy as np

from apvlm.world.sim.robots import RobotSpec

__all__ = ["KEEP_FRACTION", "MIN_FACES", "TOLERANCE_M", "simplify_far_links"]

KEEP_FRACTION = 0.1
"""The share of a far link's visual triangles that is drawn."""

MIN_FACES = 200
"""Meshes with fewer triangles are drawn as they are."""

TOLERANCE_M = 0.005
"""A simplified mesh whose bounding box differs by more [m] on any side is not used."""

_WELD_M = 1e-6
"""Vertices closer than this [m] are one (the compiled mesh repeats a vertex for each normal)."""

_AGGRESSION = 3.0
"""fast_simplification's ``agg``: below its default of 7, collapses keep closer to the surface
(on the Panda's links: within 0.1-0.3 mm of the original bounding box instead of 0.5-1.6 mm)."""

_SIMPLIFIED: dict[tuple[str, str, str | None], dict[str, tuple[np.ndarray, np.ndarray]]] = {}
"""Per robot model file: each far visual mesh's simplified vertices (in its file's frame) and faces."""


def simplify_far_links(spec: mujoco.MjSpec, robot_mjcf: Path, robot: RobotSpec) -> None:
    """Give the far links' visual meshes of ``spec`` (the robot's, parsed and not compiled) their
    simplified vertices and faces (computed once per process and robot file)."""
    key = (str(robot_mjcf), robot.flange_body, robot.meshdir)
    if key not in _SIMPLIFIED:
        flange = spec.body(robot.flange_body)
        near = {robot.flange_body, *(b.name for b in flange.find_all(mujoco.mjtObj.mjOBJ_BODY))}
        if spec.compiler.inertiafromgeom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE:
            near.update(b.name for b in spec.bodies)
        else:
            near.update(b.name for b in spec.bodies if not b.explicitinertial)
        as_in_file = frozenset(m.name for m in spec.meshes if m.name and _as_in_file(m))
        _SIMPLIFIED[key] = _simplified(spec.copy().compile(), frozenset(near), as_in_file)
    for name, (vertices, faces) in _SIMPLIFIED[key].items():
        mesh = spec.mesh(name)
        mesh.file = ""
        mesh.uservert = vertices.ravel().tolist()
        mesh.userface = faces.ravel().tolist()


def _simplified(
    model: mujoco.MjModel, kept: frozenset[str], as_in_file: frozenset[str]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The visual meshes of ``model`` (the robot alone, compiled) named in ``as_in_file``
    simplified, but those a body of ``kept`` also uses (the flange's bodies, and those whose mass
    the compiler takes from their geoms)."""
    far: dict[int, bool] = {}  # mesh id: only visual geoms of far bodies use it
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        near = model.body(int(model.geom_bodyid[g])).name in kept
        collides = bool(model.geom_contype[g] or model.geom_conaffinity[g])
        mesh = int(model.geom_dataid[g])
        far[mesh] = far.get(mesh, True) and not (near or collides)
    out = {}
    for mesh, only_far in far.items():
        if not only_far or model.mesh_facenum[mesh] < MIN_FACES or model.mesh(mesh).name not in as_in_file:
            continue
        simplified = _simplify(model, mesh)
        if simplified is not None:
            out[model.mesh(mesh).name] = simplified
    return out


def _as_in_file(mesh: mujoco.MjsMesh) -> bool:
    """Whether the mesh's file vertices are taken as they are (no scale, no reference frame), so
    that its simplified vertices can be given back in the file's frame."""
    return bool(
        np.allclose(mesh.scale, 1.0) and np.allclose(mesh.refpos, 0.0) and np.allclose(mesh.refquat, [1, 0, 0, 0])
    )


def _simplify(model: mujoco.MjModel, mesh: int) -> tuple[np.ndarray, np.ndarray] | None:
    """One mesh's vertices and faces simplified, the vertices back in the frame of its file; None
    when the simplified mesh's bounding box strays more than :data:`TOLERANCE_M` from the mesh's.

    The compiler moved the file's vertices into the mesh's inertial frame (``mesh_pos``,
    ``mesh_quat``); given back in the file's frame, the simplified mesh is compiled into the same
    place on its link.
    """
    v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    vertices = model.mesh_vert[v0 : v0 + nv].astype(np.float64)
    grid = np.round(vertices / _WELD_M).astype(np.int64)
    grid -= grid.min(0)
    span = int(grid.max()) + 1
    if span >= 2**21:  # a mesh over 2 m: its welded keys would not fit in an int64
        return None
    _, first, index = np.unique((grid[:, 0] * span + grid[:, 1]) * span + grid[:, 2], True, True)
    faces = index[model.mesh_face[f0 : f0 + nf]].astype(np.int32)
    points, simple = fast_simplification.simplify(
        vertices[first], faces, target_reduction=1.0 - KEEP_FRACTION, agg=_AGGRESSION
    )
    used, simple = np.unique(simple, return_inverse=True)  # the vertices a face still uses, renumbered
    points, simple = points[used], simple.reshape(-1, 3)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.mesh_quat[mesh])
    points, vertices = (p @ R.reshape(3, 3).T + model.mesh_pos[mesh] for p in (points, vertices))
    if np.abs(np.r_[points.min(0) - vertices.min(0), points.max(0) - vertices.max(0)]).max() > TOLERANCE_M:
        return None
    return points, simple
