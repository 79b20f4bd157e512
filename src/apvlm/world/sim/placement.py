"""From a scene file to object poses on the table: resting, ``inside`` placement and jitter.

Every top-level object is posed by its ``euler_deg`` and then lifted so that its lowest point
touches the table (z = 0) plus the file's ``pos[2]``: a tilted container rests on its rim edge
without intersecting the table. A content object (``inside = "..."``) rests on its container's
inside floor, slid towards the downhill side of the wall when the container is tilted, and takes
the container's orientation; several contents of one container stand side by side, packed as
:func:`~apvlm.core.scene_rules.packing` arranges them, and slide downhill together. Jitter (see
:mod:`apvlm.core.scene`) moves a container together with its contents, and the goal view's
position with the target's group; the goal view's orientation is not yawed with it (see
:func:`place_scene`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apvlm.core.errors import SceneError
from apvlm.core.geometry import euler_xyz_to_matrix, look_at_rotation, make_transform, rot_z
from apvlm.core.scene import Scene, SceneObject
from apvlm.core.scene_rules import CLEARANCE_M, envelope, packing
from apvlm.world.sim.objects import ObjectShape, support_min_z
from apvlm.world.sim.shapes import make_shape

__all__ = ["PlacedObject", "Placement", "place_scene"]


@dataclass(frozen=True)
class PlacedObject:
    """An object with its world pose: ``T_base_obj`` (4, 4), object frame as in :mod:`objects`."""

    spec: SceneObject
    shape: ObjectShape
    T_base_obj: np.ndarray


@dataclass(frozen=True)
class Placement:
    """All objects of a scene posed for one trial, the trial's goal view (the file's, or derived),
    and the table top they stand on (the scene's ``table``: ``plain``, ``wood`` or ``cloth``)."""

    objects: tuple[PlacedObject, ...]
    T_base_goal: np.ndarray
    table: str = "plain"

    def by_name(self, name: str) -> PlacedObject:
        return next(o for o in self.objects if o.spec.name == name)


def _rest_on_table(shape: ObjectShape, R: np.ndarray, xy: np.ndarray, z_offset: float) -> np.ndarray:
    lowest = min(support_min_z(part, R, np.zeros(3)) for part in shape.parts)
    return np.array([xy[0], xy[1], z_offset - lowest])


def _inside_pose(host: PlacedObject, offset: np.ndarray, reach: float) -> np.ndarray:
    """Pose of a content object resting on the floor of its (possibly tilted) host.

    Args:
        host: The container, posed.
        offset: (2,) the content's axis from its pack's centre, in the host's xy plane [m]
            (:func:`~apvlm.core.scene_rules.packing`).
        reach: The pack's reach about its centre [m]: how far the pack slides downhill.
    """
    floor, inner_radius = host.shape.cavity_floor, host.shape.inner_radius
    if floor is None or inner_radius is None:
        raise SceneError(f"{host.spec.name!r} is a {host.spec.kind}, which has no cavity to hold an object")
    R_host = host.T_base_obj[:3, :3]
    down_local = R_host.T @ np.array([0.0, 0.0, -1.0])
    lateral = down_local[:2]
    slide = np.zeros(2)
    if np.linalg.norm(lateral) > 1e-6:
        room = max(0.0, inner_radius - reach - CLEARANCE_M)
        slide = room * lateral / np.linalg.norm(lateral)
    p_local = np.array([slide[0] + offset[0], slide[1] + offset[1], floor + CLEARANCE_M])
    return host.T_base_obj @ make_transform(np.eye(3), p_local)


def _derived_goal(targets: list[PlacedObject], host: PlacedObject | None) -> np.ndarray:
    """A goal view when the file gives none: 0.2 m out of the host's opening, looking at the
    target (the mean of the centres of a count query's group, :attr:`Scene.target_group`).

    Without a host, 0.25 m straight above the target, looking down.
    """
    centre = np.mean([t.T_base_obj @ np.array([0.0, 0.0, t.shape.half_height, 1.0]) for t in targets], axis=0)
    if host is None:
        eye = centre[:3] + np.array([0.0, 0.0, 0.25])
    else:
        rim = host.T_base_obj @ np.array([0.0, 0.0, host.shape.opening_height, 1.0])
        eye = rim[:3] + 0.2 * host.T_base_obj[:3, 2]
    return make_transform(look_at_rotation(eye, centre[:3], up=np.array([0.0, 1.0, 0.0])), eye)


def place_scene(scene: Scene, rng: np.random.Generator | None = None) -> Placement:
    """Pose every object of ``scene``; with ``rng``, apply the scene's jitter.

    Args:
        scene: The validated scene.
        rng: Trial randomness; ``None`` gives the nominal layout of the file.
    """
    shapes = {o.name: make_shape(o.kind, o.dims(), rgba=o.base_rgba()) for o in scene.objects}
    placed: dict[str, PlacedObject] = {}
    group_motion: dict[str, np.ndarray] = {}  # top-level name -> jitter transform about its position
    for obj in scene.objects:
        if obj.inside is not None:
            continue
        R = euler_xyz_to_matrix(np.deg2rad(obj.euler_deg))
        p = _rest_on_table(shapes[obj.name], R, np.asarray(obj.pos[:2]), obj.pos[2])
        T = make_transform(R, p)
        J = np.eye(4)
        if rng is not None:
            radius = scene.jitter.pos_m * np.sqrt(rng.uniform())
            angle = rng.uniform(0.0, 2.0 * np.pi)
            yaw = np.deg2rad(rng.uniform(-scene.jitter.yaw_deg, scene.jitter.yaw_deg))
            about = make_transform(np.eye(3), [p[0], p[1], 0.0])
            shift = make_transform(rot_z(yaw), [radius * np.cos(angle), radius * np.sin(angle), 0.0])
            J = about @ shift @ np.linalg.inv(about)
        group_motion[obj.name] = J
        placed[obj.name] = PlacedObject(obj, shapes[obj.name], J @ T)
    for host_name in placed.copy():
        contents = [o for o in scene.objects if o.inside == host_name]
        if not contents:
            continue
        offsets, reach = packing([envelope(o.kind, o.dims()) for o in contents])
        for obj, offset in zip(contents, offsets, strict=True):
            placed[obj.name] = PlacedObject(obj, shapes[obj.name], _inside_pose(placed[host_name], offset, reach))
    target = scene.target
    group = target.inside or target.name
    if scene.goal is not None:
        # The position follows the target's group; the orientation stays the file's: a view
        # yawed with the jitter is one no action of the paper's spaces can take (they look down,
        # rotated about base x and y only), so its OE would carry an error no agent could remove.
        p_goal = (group_motion[group] @ np.array([*scene.goal.pos, 1.0]))[:3]
        T_goal = make_transform(euler_xyz_to_matrix(np.deg2rad(scene.goal.euler_deg)), p_goal)
    else:
        counted = [placed[name] for name in scene.target_group]
        T_goal = _derived_goal(counted, placed[target.inside] if target.inside else None)
    return Placement(tuple(placed[o.name] for o in scene.objects), T_goal, scene.table)
