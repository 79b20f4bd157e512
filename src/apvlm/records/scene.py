"""What an episode's table held, as records store it: the objects, the markers and the table top.

Readers draw an episode from these (path plots, the rerun recording) without placing the scene
again. The writer takes them from the world the episode ran in: the marker layout from every
world, the objects and the table from a simulated world, which knows where it put them (a real
world does not, and records markers only).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from apvlm.records.pose import Pose, vec3, vec4

__all__ = ["PartRecord", "ObjectRecord", "MarkerRecord", "BoxRecord", "SceneRecord", "scene_record"]

_STRICT = ConfigDict(frozen=True, extra="forbid")

Rgba = tuple[float, float, float, float]


class PartRecord(BaseModel):
    """One primitive of an object.

    Attributes:
        type: ``box``, ``cylinder``, ``sphere``, ``capsule`` or ``ellipsoid``.
        size: MuJoCo size semantics [m]: half sizes (box, ellipsoid), radius (sphere), or
            radius and half length along the part's z (cylinder, capsule).
        pose: ``T_base_part``: the part's centre and axes in the base frame.
        rgba: Colour, components in [0, 1].
    """

    model_config = _STRICT

    type: Literal["box", "cylinder", "sphere", "capsule", "ellipsoid"]
    size: tuple[float, ...]
    pose: Pose
    rgba: Rgba


class ObjectRecord(BaseModel):
    """One object of the scene as it was placed for the trial.

    Attributes:
        name: The object's name in the scene file.
        kind: Its procedural kind (``mug``, ``ball``, ...).
        target: Whether the query asks about it.
        rgba: Its colour.
        pose: ``T_base_obj``, object frame z up, base on z = 0 of the object.
        parts: Its primitives, in the base frame.
    """

    model_config = _STRICT

    name: str
    kind: str
    target: bool
    rgba: Rgba
    pose: Pose
    parts: tuple[PartRecord, ...]


class MarkerRecord(BaseModel):
    """One ArUco marker: its id and ``T_base_marker`` (ArUco axes, centre of the black square)."""

    model_config = _STRICT

    id: int
    pose: Pose


class BoxRecord(BaseModel):
    """An axis-aligned box: ``centre`` (3,) and ``half_size`` (3,) [m], base frame, and its colour."""

    model_config = _STRICT

    centre: tuple[float, float, float]
    half_size: tuple[float, float, float]
    rgba: Rgba


class SceneRecord(BaseModel):
    """The static things of an episode's table.

    Attributes:
        markers: The marker layout.
        marker_size: Side of a marker's black square [m].
        card_size: Side of the white card it is printed on [m].
        reference_id: The marker the grid is anchored on.
        objects: The objects, in scene-file order (empty when the world does not know them).
        table: The table top's box (its top face is z = 0), or None when unknown.
    """

    model_config = _STRICT

    markers: tuple[MarkerRecord, ...]
    marker_size: float
    card_size: float
    reference_id: int
    objects: tuple[ObjectRecord, ...] = ()
    table: BoxRecord | None = None


def _objects(placement: Any) -> tuple[ObjectRecord, ...]:
    from apvlm.core.geometry import make_transform

    out = []
    for placed in placement.objects:
        rgba = vec4(placed.spec.rgba or placed.shape.rgba)
        T_obj = placed.T_base_obj
        parts = tuple(
            PartRecord(
                type=part.type,
                size=tuple(round(float(v), 6) for v in part.size),
                rgba=vec4(part.rgba or rgba),
                pose=Pose.from_matrix(T_obj @ make_transform(np.asarray(part.R), part.pos)),
            )
            for part in placed.shape.parts
        )
        out.append(
            ObjectRecord(
                name=placed.spec.name,
                kind=placed.spec.kind,
                target=bool(placed.spec.target),
                rgba=rgba,
                pose=Pose.from_matrix(T_obj),
                parts=parts,
            )
        )
    return tuple(out)


def scene_record(world: Any) -> SceneRecord:
    """The scene record of a world: its marker layout and, for a simulated world, objects and table.

    Args:
        world: The world the episode ran in (its ``markers``; a simulated world's ``placement``).
    """
    from apvlm.perception.marker_layout import card_size

    layout = world.markers
    markers = tuple(MarkerRecord(id=m.id, pose=Pose.from_matrix(m.T_base_marker)) for m in layout.markers)
    # Only a simulated world knows where the objects and the table are (its ground truth); a real
    # one records its markers only.
    placement = getattr(world, "placement", None)
    objects = _objects(placement) if placement is not None else ()
    box = getattr(world, "table", None)
    table = BoxRecord(centre=vec3(box.centre), half_size=vec3(box.half_size), rgba=vec4(box.rgba)) if box else None
    return SceneRecord(
        markers=markers,
        marker_size=float(layout.size),
        card_size=round(float(card_size(layout)), 6),
        reference_id=layout.reference_id,
        objects=objects,
        table=table,
    )
